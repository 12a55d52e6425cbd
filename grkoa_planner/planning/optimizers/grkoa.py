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
GRKOA, Gravitational-Reconfiguration KOA (docs/ALGORITHMS.md §2).

KOA (koa.py) with three changes, each behind a switch for ablation:

- G1 ``gravity``: inter-planet gravity Fgs replaces Fg in the exploration move (§2.1);
- G2 ``levy``: a Mantegna Levy step is added to the exploration move (§2.2);
- G3 ``pso``: a persistent, clamped PSO velocity is added to the exploitation move (§2.3).

GRKOA's own random numbers are drawn after KOA's and only for the switches that are on,
so with all three off (and ``literal_brackets=False``) a run is bit-identical to KOA's.
"""

import math

import numpy as np
from scipy.spatial.distance import pdist, squareform
from scipy.special import gamma as gamma_fn

from .base import inertia, pso_velocity
from .koa import EPS, KOA
from ...settings import GRKOAHyper


def mantegna_sigma(beta: float) -> float:
    """Sigma of the Gaussian numerator in Mantegna's Levy step (§2.2); 0.696575 at 1.5."""
    num = gamma_fn(1 + beta) * math.sin(math.pi * beta / 2)
    den = gamma_fn((1 + beta) / 2) * beta * 2 ** ((beta - 1) / 2)
    return float((num / den) ** (1 / beta))


class GRKOA(KOA):
    """
    KOA plus inter-planet gravity, a Levy exploration step and a PSO exploitation step.

    Takes KOA's keyword arguments and: ``gravity``, ``levy``, ``pso`` (switch G1/G2/G3);
    ``partner_mode`` ('single': one random partner j != i; 'mean': the mean over all
    j != i, §2.1-7); ``levy_beta``, ``levy_scale`` (step = levy_scale * s * (ub - lb));
    ``vmax_frac`` (|Vp| <= vmax_frac * (ub - lb)); ``w_max``, ``w_min``, ``c1``, ``c2`` (the
    PSO velocity); ``literal_brackets`` (the seed's bracket placement in the exploitation
    formula, h-term outside (1 - U1), §2.3).
    """

    name = 'grkoa'

    Hyper = GRKOAHyper
    # The hyper-parameters GRKOAHyper adds to KOA's, set by Optimizer.__init__.
    gravity: bool
    levy: bool
    pso: bool
    partner_mode: str
    levy_beta: float
    levy_scale: float
    vmax_frac: float
    w_max: float
    w_min: float
    c1: float
    c2: float
    literal_brackets: bool

    def __init__(self, hyper=None, **overrides):
        super().__init__(hyper, **overrides)
        self.sigma_u = mantegna_sigma(self.levy_beta)

    def _initialize(self) -> None:
        """Initialise as KOA does, plus the PSO memory of G3 (§2.3)."""
        super()._initialize()
        self.Vp = np.zeros_like(self.X)  # (N, D) persistent PSO velocity, zero at start
        self.P = self.X.copy()  # (N, D) historical best of each planet
        self.fP = self.fit.copy()  # (N,)
        self._vmax = self.vmax_frac * self._span  # (D,)

    def _draw(self):
        """Draw KOA's numbers, then GRKOA's, only for the switches that are on."""
        rnd = super()._draw()
        N, D, rng = self.N, self.D, self.rng
        if self.gravity:
            if self.partner_mode == 'single':
                rnd.j = (self._rows + rng.integers(1, N, size=N)) % N  # (N,) j != i, §2.1-1
                rnd.r2 = rng.random(N)  # (N,) §2.1-4
            else:
                rnd.r2 = rng.random((N, N))  # (N, N) one per pair
        if self.levy:
            rnd.levy_uv = rng.standard_normal((2, N, D))  # (2, N, D) §2.2
        if self.pso:
            rnd.r_pso = rng.random((2, N, D))  # (2, N, D) §2.3
        return rnd

    # ---- G1: inter-planet gravity (§2.1) ----------------------------------------------
    def _force(self, q, rnd) -> np.ndarray:
        """Fgs = Fg + s Fgp, replacing Fg in the exploration move (§2.1-6): (N,)."""
        Fg = super()._force(q, rnd)
        if not self.gravity:
            return Fg
        if self.partner_mode == 'single':
            return Fg + self._partner_force(q, rnd)
        return Fg + self._mean_partner_force(q, rnd)

    def _partner_force(self, q, rnd) -> np.ndarray:
        """s_i Fgp_ij for one random partner j_i != i (§2.1-1..5): (N,)."""
        X, j = self.X, rnd.j
        d = X - X[j]  # (N, D)
        dn = np.sqrt(np.einsum('ij,ij->i', d, d)) / (_max_pair_distance(X) + EPS)  # §2.1-2
        # mu(t) of Eq. 12 (the MATLAB overwrite of §1.9-1 touches Eq. 15 only).
        Fgp = 0.5 * (self.e + self.e[j]) * q.mu * q.mn * q.mn[j] / (dn**2 + EPS) + rnd.r2  # (N,)
        return np.where(q.R[j] <= q.R, Fgp, -Fgp)  # + if the partner is nearer the sun

    def _mean_partner_force(self, q, rnd) -> np.ndarray:
        """(1 / (N - 1)) sum_{j != i} s_ij Fgp_ij, the 'extended' form as a mean (§2.1-7)."""
        Dm = squareform(pdist(self.X))  # (N, N)
        dn = Dm / (Dm.max() + EPS)
        Fgp = (
            0.5 * (self.e[:, None] + self.e) * q.mu * np.outer(q.mn, q.mn) / (dn**2 + EPS) + rnd.r2
        )  # (N, N)
        sF = np.where(q.R <= q.R[:, None], Fgp, -Fgp)  # row i, column j
        np.fill_diagonal(sF, 0.0)
        return sF.sum(axis=1) / (self.N - 1)

    # ---- G2: Levy step in the exploration move (§2.2) ---------------------------------
    def _explore(self, q, rnd) -> np.ndarray:
        """
        Move as KOA's Eq. 25 (with Fgs), plus levy_scale * s * (ub - lb) on every dimension.

        The seed's formula drops Eq. 25's flag F2 and writes r for |n|; both are kept as in
        KOA (§2.2). Scale alternatives (not offered): the literal MATLAB 0.01 s is inert on
        a 0-100 box; Yang's 0.01 s (X - Xs) vanishes as the swarm converges.
        """
        XA = super()._explore(q, rnd)  # before repair
        if self.levy:
            u, v = rnd.levy_uv  # (N, D) each
            s = self.sigma_u * u / np.abs(v) ** (1 / self.levy_beta)  # Mantegna step
            XA += (self.levy_scale * self._span) * s
        return XA

    # ---- G3: PSO velocity in the exploitation move (§2.3) -----------------------------
    def _exploit(self, q, rnd) -> np.ndarray:
        """Move as KOA's Eq. 26 (or the seed's literal brackets), plus the updated velocity Vp."""
        if self.literal_brackets:
            Xm, step = self._exploit_terms(q, rnd)
            XB = np.where(rnd.U1, self.X, Xm) + step  # U1 X + (1 - U1) Xm + h (Xm - Xa)
        else:
            XB = super()._exploit(q, rnd)
        if self.pso:
            XB += self._pso_velocity(q, rnd)
        return XB

    def _pso_velocity(self, q, rnd) -> np.ndarray:
        """
        Update Vp on the exploiting rows and return it: (N, D) (§2.3, §2.6-7/8/10).

        P == X under KOA's elitism, so the cognitive term is zero (§2.6-9); it is kept so
        the update stays right if that ever changes. Vp is kept even if the move is
        rejected, as in standard PSO.
        """
        w = inertia(self.w_max, self.w_min, q.k, self.K)  # ends at w_min
        r1, r2 = rnd.r_pso  # (N, D) each
        V = pso_velocity(
            self.Vp,
            self.X,
            self.P,
            q.diff,
            r1,
            r2,
            w,  # q.diff = Xs - X
            self.c1,
            self.c2,
            self._vmax,
        )
        self.Vp = np.where(rnd.isB[:, None], V, self.Vp)
        return self.Vp

    def _sequential_candidates(self, q, rnd, i: int) -> np.ndarray:
        """As KOA's, but only planet i's PSO velocity may change in its step."""
        if not self.pso:
            return super()._sequential_candidates(q, rnd, i)
        Vp = self.Vp.copy()
        Xc = super()._sequential_candidates(q, rnd, i)
        Vp[i] = self.Vp[i]
        self.Vp = Vp
        return Xc

    def _select(self, Xc: np.ndarray, fc: np.ndarray) -> None:
        """Select as KOA does; with G3 on, also update each planet's PSO memory P."""
        super()._select(Xc, fc)
        if self.pso:
            better = fc < self.fP  # (N,)
            np.copyto(self.P, Xc, where=better[:, None])
            np.copyto(self.fP, fc, where=better)


def _max_pair_distance(X: np.ndarray) -> float:
    """
    Return the largest distance between two rows of X (N, D).

    From the Gram matrix, |xi|^2 + |xj|^2 - 2 xi.xj: one matrix product instead of scipy's
    pdist, whose call overhead was a quarter of a GRKOA sweep. It differs from pdist's value
    by rounding only (final path lengths by <= 4e-13 over 600 runs).
    """
    sq = np.einsum('ij,ij->i', X, X)  # (N,)
    D2 = sq[:, None] + sq[None, :] - 2.0 * (X @ X.T)  # (N, N)
    return float(np.sqrt(max(D2.max(), 0.0)))
