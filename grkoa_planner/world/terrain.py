# Copyright 2026 grkoa_planner developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""
The terrain interface: the questions every reader of the ground asks.

A terrain answers, for points and for straight segments of a path:

- ``height(x, y)`` and ``height_gradient(x, y)``: the ground and its slope at points, any
  shape, vectorised;
- ``segment_extremes(A, B, floor, ceiling)``: along every point of every straight segment
  A-B, whether the clearance stays at least ``floor`` and the height above ground at most
  ``ceiling`` (0: no ceiling), with the least clearance and the greatest height found and
  a witness point of each violation (``SegmentExtremes``);
- ``cost_deficits(...)``: the same question asked by the optimiser's objective on a whole
  population of polylines, as deficits that a penalty can weigh;
- ``lattice_heights(hx, hy)``: the ground the corridor search must clear at the nodes of
  a regular half-step lattice;
- ``setup_work(bounds_min, bounds_max)``: the work of preparing the terrain for a box, in
  the units the node's resource budget charges; ``prepare()`` does that work now.

Two kinds implement it: Gaussian hills (world/hills.py) and a bilinear elevation grid
(world/grid.py, loaded from GeoTIFF or .npy by world/raster.py). The cost, ``check_path``,
the corridors, the refinement, the markers and the plots ask a ``Terrain``; none of them
knows which kind it is.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable, Tuple

import numpy as np

# A violation shallower than this (metres) is rounding, not a violation: the start and the
# goal are validated at clearance exactly, and the segment checks evaluate the ground by
# other formulas (the bilinear coefficients of a cell, a hill's Taylor bound) than a point.
TOLERANCE = 1e-9


@dataclass(frozen=True)
class SegmentExtremes:
    """What ``Terrain.segment_extremes`` found along S segments."""

    min_clearance: np.ndarray  # (S,) least z - ground found (exact for the grid)
    max_agl: np.ndarray  # (S,) greatest z - ground found (exact for the grid)
    floor_bad: np.ndarray  # (S,) bool: some point is below ground + floor
    ceiling_bad: np.ndarray  # (S,) bool: some point is above ground + ceiling
    floor_points: np.ndarray  # (q, 3) a point of each floor violation (or undecided piece)
    ceiling_points: np.ndarray  # (r, 3) a point of each ceiling violation (or undecided piece)


class Terrain(ABC):
    """The ground under the box: heights, slopes and exact checks of straight segments."""

    kind = 'terrain'

    @abstractmethod
    def height(self, x, y) -> np.ndarray:
        """Ground z at points (x, y) of any matching shape."""

    @abstractmethod
    def height_gradient(self, x, y) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground z and its x and y derivatives at points (x, y): three arrays."""

    def height_function(self) -> Callable[[np.ndarray], np.ndarray]:
        """
        Return a height function of points XY (2, ...) -> (...) for one hot loop.

        The default calls ``height``; a kind may return a faster one with work buffers of
        its own (so the function is not shared between threads, but the terrain is).
        """
        return lambda XY: self.height(XY[0], XY[1])

    def gradient_function(self) -> Callable[[np.ndarray, np.ndarray], Tuple]:
        """
        Return a (x, y) -> (z, dz/dx, dz/dy) function for one user's hot loop.

        The default is ``height_gradient``; a kind may return a faster, less precise one
        (a refinement's proposal is checked exactly afterwards).
        """
        return self.height_gradient

    @property
    @abstractmethod
    def curvature_bound(self) -> float:
        """Return a bound on |d^2 z / ds^2| along horizontal lines (for margins)."""

    def path_curvature(self, P: np.ndarray) -> float:
        """
        Return a bound on the ground's bend near a polyline P (M, 3), for margins only.

        The default is ``curvature_bound``; a kind may give a tighter, local one.
        """
        return self.curvature_bound

    @abstractmethod
    def segment_extremes(
        self, A: np.ndarray, B: np.ndarray, floor: float, ceiling: float = 0.0, report: bool = True
    ) -> SegmentExtremes:
        """
        Check every point of segments A-B (S, 3): clearance >= floor, AGL <= ceiling.

        ``report`` False: the verdicts alone (a kind may then report the extremes it
        happened to find rather than search them out).
        """

    @abstractmethod
    def cost_deficits(
        self, heights, Q, dQ, h2, seg_len, floor, spacing, ceiling=0.0, paper=False, kappa=None
    ):
        """
        Deficits of N polylines for the objective: (f (N, M), rows (T,), fi (T,)).

        ``f`` at the samples and ``fi`` at extra checks (of polyline ``rows``) are > 0
        where the ground (or the ceiling) is violated, by that much; a polyline with no
        positive deficit is one ``segment_extremes`` accepts on every segment (the ends of
        a hill terrain's first and last segments aside, see world/hills.py). ``heights``
        is this user's ``height_function()``; Q (3, N, M) the samples, dQ (3, N, M-1)
        the steps, h2 and seg_len (N, M-1); ``paper`` keeps the paper mode's objective;
        ``kappa`` is the curvature bound to use (default: ``curvature_bound``).
        """

    @abstractmethod
    def lattice_heights(self, hx: np.ndarray, hy: np.ndarray):
        """
        Return the ground at the nodes of a regular lattice hx (a,) x hy (b,): two (a, b).

        (highest, lowest): the ground the corridor search must clear at each node, and the
        ground its ceiling counts from.
        """

    def prepare(self) -> 'Terrain':
        """
        Compute now the set-up that the first check or plan would otherwise pay; return self.

        The node calls it on its set-up thread, so that neither the executor (which
        re-checks the latched path after a change) nor a plan pays it. The tables are
        cached on the terrain, which may be shared between threads: building one twice is
        harmless.
        """
        self.curvature_bound
        return self

    @abstractmethod
    def setup_work(self, bounds_min, bounds_max) -> float:
        """Return the work of preparing this terrain for a box (cells, hills x cells)."""

    @abstractmethod
    def height_range(self) -> Tuple[float, float]:
        """Lowest and highest ground over the terrain's own extent (or the box's)."""

    def describe(self) -> str:
        """One line for logs and status."""
        return self.kind
