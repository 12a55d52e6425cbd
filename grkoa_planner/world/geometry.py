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
The geometry kernels the path cost and the path check share (cost.py).

- ``segment_steps``: the steps, horizontal length^2 and length of polylines;
- ``segment_axis_distance`` / ``_segment_distance``: the exact horizontal distance from
  points (threat axes) to segments;
- ``terrain_deficits``: the terrain check of polylines, proven for every point of every
  segment from the terrain's curvature bound.
"""

import numpy as np


def segment_axis_distance(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Exact 2-D distance from points C (K, 2) to segments A-B (..., 2): (K, ...)."""
    A = np.moveaxis(np.asarray(A, dtype=float), -1, 0)  # (2, ...)
    B = np.moveaxis(np.asarray(B, dtype=float), -1, 0)
    C = np.asarray(C, dtype=float).T.reshape((2, -1) + (1,) * (A.ndim - 1))  # (2, K, 1..)
    return _segment_distance(A[:, None], (B - A)[:, None], C)


def _segment_distance(A, D, C):
    """
    Distance from points C to segments A + t D, t in [0, 1]; x and y planes first.

    A, D and C are (2, ...) arrays that broadcast together: the planes go first so that
    each operation runs over the long segment axis, both coordinates in one call.
    """
    DD = D * D
    inv = DD[0] + DD[1]
    np.maximum(inv, 1e-300, out=inv)  # a zero-length segment gives t = 0: its start
    np.divide(1.0, inv, out=inv)
    P = C - A  # (2, ...)
    PD = P * D
    t = PD[0] + PD[1]
    t *= inv
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    P -= t * D
    P *= P
    d = P[0] + P[1]
    return np.sqrt(d, out=d)


def segment_steps(Q: np.ndarray):
    """
    Return the steps of polylines Q (3, N, M), their horizontal length^2 and their length.

    Shapes (3, N, M-1), (N, M-1), (N, M-1): the segment data the cost and check_path share.
    """
    dQ = Q[:, :, 1:] - Q[:, :, :-1]
    sq = dQ * dQ
    h2 = sq[0] + sq[1]
    return dQ, h2, np.sqrt(h2 + sq[2])


def terrain_deficits(
    terrain, Q, dQ, h2, seg_len, clearance, spacing, kappa, points=False, local_kappa=None
):
    """
    Terrain deficits of N polylines, proven for every point of every segment.

    ``f = terrain(x, y) + clearance - z`` is > 0 where a point is too low. Along a straight
    segment of horizontal length h, the terrain departs from the chord between its ends by
    at most ``kappa h^2 / 8`` (kappa bounds its second derivative), while z is linear; so
    ``max(f_a, f_b) + kappa h^2 / 8 <= 0`` proves the whole segment clear from its two ends.
    A segment that this does not prove is split into ceil(length / spacing) equal pieces,
    and f is evaluated at their inner points too, each with its piece's margin; the ends
    take the larger margin of their two segments. Start and goal (validated on their own)
    have margin 0. ``local_kappa(idx, room)`` (flat segment indices (U,) and the margin
    each can afford, -max(f_a, f_b) (U,) -> bounds (U,)), if given, replaces kappa on the
    segments that kappa cannot prove clear: a tighter bound near them alone
    (world/hills.py), so a narrow hill far away costs nothing here.

    Inputs: ``terrain`` maps points XY (2, ...) to heights (...); Q (3, N, M) the
    samples' x, y, z; dQ (3, N, M-1) the segment steps; h2 and
    seg_len (N, M-1) their horizontal length squared and their length. Returns f (N, M) at
    the samples with margins included, rows (T,) the polyline of each inner check point,
    fi (T,) their deficits with margins; and with ``points`` also their coordinates (T, 3).
    """
    N, M = Q.shape[1:]
    f = terrain(Q[:2])  # (N, M)
    f += clearance
    f -= Q[2]
    m_full = h2 * (kappa / 8.0)  # == kappa h2 / 8 exactly: 8 is a power of two
    worst = np.maximum(f[:, :-1], f[:, 1:])
    worst += m_full
    unsafe = np.flatnonzero(worst > 0)  # (U,) flat
    if local_kappa is not None and unsafe.size:
        ends = np.maximum(f[:, :-1], f[:, 1:]).ravel()[unsafe]
        m_full.ravel()[unsafe] = h2.ravel()[unsafe] * (local_kappa(unsafe, -ends) / 8.0)
        unsafe = unsafe[ends + m_full.ravel()[unsafe] > 0]
    p = np.maximum(np.ceil(seg_len.ravel()[unsafe] / spacing), 1.0)  # (U,) pieces
    m_seg = m_full.copy()
    m_seg.ravel()[unsafe] = m_full.ravel()[unsafe] / (p * p)  # (N, M-1)
    f[:, 1:-1] += np.maximum(m_seg[:, :-1], m_seg[:, 1:])
    split = p > 1
    idx = unsafe[split]  # segments to split
    if not idx.size:
        empty = np.zeros(0)
        rows = np.zeros(0, dtype=np.intp)
        return (f, rows, empty, np.zeros((0, 3))) if points else (f, rows, empty)
    p = p[split]
    inner = (p - 1).astype(np.intp)  # (S,) inner points
    row = idx // (M - 1)  # (S,) polyline
    per_seg = np.concatenate(
        [
            Q.reshape(3, -1)[:, idx + row],  # its start x, y, z
            dQ.reshape(3, -1)[:, idx],  # its step
            [m_seg.ravel()[idx], p, np.cumsum(inner) - p, row],
        ]
    )  # (10, S)
    rep = np.repeat(per_seg, inner, axis=1)  # (10, T)
    frac = np.arange(rep.shape[1]) - rep[8]  # k in 1 .. p-1: base is the offset - 1
    frac /= rep[7]  # (T,) in (0, 1)
    P = rep[3:6] * frac  # (3, T) points
    P += rep[:3]
    fi = terrain(P[:2])
    fi += clearance
    fi -= P[2]
    fi += rep[6]
    rows = rep[9].astype(np.intp)
    if points:
        return f, rows, fi, P.T
    return f, rows, fi
