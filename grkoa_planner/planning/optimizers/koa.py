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
KOA, the Kepler Optimization Algorithm (Abdel-Basset et al. 2023; docs/ALGORITHMS.md §1).

Two update orders (``update_order``):

- ``'snapshot'`` (the default), synchronous ("parallel") semantics (§0, §1.8): every
  candidate of a sweep is computed from the sweep-start population and sun, the batch is
  evaluated at once, then elitism selects. Both branches are computed for every planet and
  masked, so a sweep has no Python loop.
- ``'sequential'``, the authors' MATLAB reference code: one planet at a time, in place. The
  per-sweep quantities (worst, distances R to the sun, masses, their normalisations, Fg,
  a1) are taken at the start of the sweep, as the reference computes them before its planet
  loop; but each planet's move reads the current positions of its partners X_a and X_b and
  the current sun, and its candidate is evaluated and selected (sun updated at once) before
  the next planet moves. It draws the same random numbers as a snapshot sweep, and costs
  N objective calls of one row per sweep instead of one call of N rows. Each planet's
  step computes every row of the candidates (and GRKOA's pair distances), so a sweep is
  about N snapshot sweeps of work: it polls ``should_stop`` before every planet's step
  (``Optimizer._poll``), so a stop takes effect within one step, not one sweep.

A sweep is split into small hooks that GRKOA (grkoa.py) extends: ``_draw`` (every random
number, in one fixed order), ``_sun_quantities`` (§1.3-1.4), ``_force`` (the force in
Eq. 25), ``_explore`` (branch A), ``_exploit`` (branch B), ``_repair`` and ``_select``.
"""

import math
from types import SimpleNamespace

import numpy as np

from .base import Optimizer
from ...settings import KOAHyper

EPS = np.finfo(float).eps  # MATLAB's eps, 2.22e-16 (§1.1)
_SCALARS = 18  # (N,) uniform draws per sweep, see KOA._draw
_VECTORS = 4  # (N, D) uniform draws per sweep
UPDATE_ORDERS = ('snapshot', 'sequential')


class KOA(Optimizer):
    """
    Kepler Optimization Algorithm; the paper's version unless ``reference_mu_bug``.

    ``mu0``, ``gamma``: mu(t) = mu0 exp(-gamma t / Tmax) (Eq. 12). ``Tc``: number of
    saw-tooth cycles of a2 (Eq. 29). ``reference_mu_bug``: emulate the reference MATLAB
    code, which overwrites mu with the Eq. 16 factor inside its planet loop (§1.9-1).
    ``update_order``: 'snapshot' (all planets from one sweep-start snapshot) or
    'sequential' (the reference code's one planet at a time, in place); see the module text.
    """

    name = 'koa'

    Hyper = KOAHyper
    # The hyper-parameters (KOAHyper's fields), set by Optimizer.__init__.
    mu0: float
    gamma: float
    Tc: int
    reference_mu_bug: bool
    update_order: str

    def __init__(self, hyper=None, **overrides):
        super().__init__(hyper, **overrides)

    # ---- hooks of the base loop ---------------------------------------------------------
    def _initialize(self) -> None:
        """Planets, eccentricities and periods (§1.2); evaluate; the sun is the best."""
        N = self.N
        self.X = self._uniform(N)  # (N, D) Eq. 3
        self.e = self.rng.random(N)  # (N,) Eq. 4
        self.T = np.abs(self.rng.standard_normal(N))  # (N,) Eq. 5
        self._T2 = self.T**2  # (N,) for Eq. 23
        self.fit = np.array(self._evaluate(self.X), dtype=float)  # (N,) own copy
        self._rows = np.arange(N)  # (N,)
        self._span = self.ub - self.lb  # (D,)

    def _iterate(self, k: int) -> None:
        """One synchronous sweep (§1.8): propose N candidates, evaluate, select."""
        if self.update_order == 'sequential':
            self._iterate_sequential(k)
            return
        rnd = self._draw()
        q = self._sun_quantities(k, rnd)
        Xc = np.where(rnd.isB[:, None], self._exploit(q, rnd), self._explore(q, rnd))
        Xc = self._repair(Xc, rnd)  # (N, D)
        self._select(Xc, self._evaluate(Xc))

    def _iterate_sequential(self, k: int) -> None:
        """
        One sweep of the reference code: planet by planet, in place, the sun updated at once.

        The same hooks as a snapshot sweep, on the same random numbers; before planet i
        moves, the positions its move reads (X_a, X_b, X_s - X) are refreshed from the
        current population, and only row i of the candidates is kept, evaluated and
        selected. Simple rather than fast: every step computes all N rows.
        """
        rnd = self._draw()
        q = self._sun_quantities(k, rnd)  # sweep-start, as the code
        fc = np.full(self.N, np.inf)
        for i in range(self.N):
            self._poll()  # one step, not one sweep
            q.diff = self.best_x - self.X  # the current sun
            q.Xa, q.Xb = self.X[rnd.a], self.X[rnd.b]  # current partners
            Xc = self._repair(self._sequential_candidates(q, rnd, i), rnd)  # (N, D)
            fc[i] = self._evaluate(Xc[[i]])[0]  # updates the sun
            self._select(Xc, fc)  # only row i is finite
            fc[i] = np.inf

    def _sequential_candidates(self, q, rnd, i: int) -> np.ndarray:
        """All rows' candidates from the current state (row i is used): (N, D)."""
        return np.where(rnd.isB[:, None], self._exploit(q, rnd), self._explore(q, rnd))

    # ---- the pieces of a sweep --------------------------------------------------------
    def _draw(self) -> SimpleNamespace:
        """
        Draw every random number of a KOA sweep, in one fixed order (§1.3-1.7).

        One call per distribution keeps the overhead small; a subclass draws its own
        numbers after these, so that KOA's stream is unchanged when it draws none.
        """
        N, D, rng = self.N, self.D, self.rng
        u = rng.random(_SCALARS * N + _VECTORS * N * D)
        m = _SCALARS * N  # the scalars' draws, then the vectors'
        scalars, vectors = u[:m], u[m:]
        (r_MS, r1, r_a1, r_eta, r, b1, b2, f1, r_Mr, r_Mv, u_s, g1, g2, u1, u2, f2, p1, p2) = (
            scalars.reshape(_SCALARS, N)
        )  # each (N,)
        rd, r_U, u_vec, u_box = vectors.reshape(_VECTORS, N, D)  # each (N, D)
        n_h, n = rng.standard_normal((2, N))  # each (N,)
        a, b = rng.integers(N, size=(2, N))  # (N,) partners; may equal i or each other
        return SimpleNamespace(
            r_MS=r_MS,
            r1=r1,
            r_a1=r_a1,
            r_eta=r_eta,
            a=a,
            b=b,
            r=r,
            r_U=r_U,
            rd=rd,
            U1=rd < r[:, None],  # (N, D) Eq. 21
            isB=b1 < b2,  # (N,) branch B, p = 0.5
            F1=np.where(f1 < 0.5, 1.0, -1.0),  # (N,) Eq. 18
            Umask=rd > r_U,  # (N, D) Eq. 17, reuses rd
            r_Mr=r_Mr,
            Mr=r_Mr * (1 - r) + r,  # (N,) Eq. 16
            r_Mv=r_Mv,
            u=u_s,
            U2=(g1 > g2).astype(float),  # (N,) Eq. 22
            u1=u1,
            u2=u2,
            u_vec=u_vec,
            F2=np.where(f2 < 0.5, 1.0, -1.0),  # (N,) Eq. 18 again
            n=n,
            n_h=n_h,
            redraw=p1 < p2,
            u_box=u_box,
        )  # bound repair, §1.7

    def _sun_quantities(self, k: int, rnd) -> SimpleNamespace:
        """Per-sweep quantities from the sweep-start snapshot (§1.3) and clocks (§1.4)."""
        X, fit, Xs, fs = self.X, self.fit, self.best_x, self.best_f
        N, K = self.N, self.K
        mu = self.mu0 * math.exp(-self.gamma * k / K)  # Eq. 12, t/Tmax = k/K
        worst = fit.max()  # Eq. 11
        diff = Xs - X  # (N, D)
        R = np.sqrt(np.einsum('ij,ij->i', diff, diff))  # (N,) Eq. 7
        below = fit - worst  # (N,) <= 0
        S = below.sum()  # <= 0
        if S == 0:  # all costs equal
            S = EPS  # §1.9-3 guard
        MS = rnd.r_MS * (fs - worst) / S  # (N,) Eq. 8
        m = below / S  # (N,) Eq. 9
        Rn, MSn, mn = _minmax(np.array((R, MS, m)))  # (N,) each, Eq. 24
        Fg = self.e * mu * MSn * mn / (Rn**2 + EPS) + rnd.r1  # (N,) Eq. 6
        MSm = MS + m  # (N,) Eqs. 15, 23
        a1 = rnd.r_a1 * np.cbrt(self._T2 * mu * MSm / (4 * math.pi**2))  # Eq. 23
        # Eq. 29 with the per-planet clock t_i = k N + i of the reference code (§1.4).
        period = K * N / self.Tc
        a2 = -1 - ((k * N + self._rows) % period) / period  # (N,)
        eta = (a2 - 1) * rnd.r_eta + 1  # (N,) Eq. 28
        return SimpleNamespace(
            k=k,
            mu=mu,
            R=R,
            Rn=Rn,
            MSm=MSm,
            mn=mn,
            Fg=Fg,
            a1=a1,
            eta=eta,
            diff=diff,
            Xa=X[rnd.a],
            Xb=X[rnd.b],
        )

    def _orbital_speed(self, q, rnd) -> np.ndarray:
        """L of Eq. 15, (N,); with the reference code's overwritten mu if asked (§1.9-1)."""
        mu = self._overwritten_mu(q, rnd) if self.reference_mu_bug else q.mu
        return np.sqrt(mu * q.MSm * np.abs(2 / (q.R + EPS) - 1 / (q.a1 + EPS)))

    def _overwritten_mu(self, q, rnd) -> np.ndarray:
        """
        Return the mu that Eq. 15 sees for each planet in the MATLAB loop, (N,) (§1.9-1).

        Planet i sees the Eq. 16 factor Mr of the last planet before it that took
        branch A with Rn < 0.5, or mu(t) if there was none.
        """
        wrote = ~rnd.isB & (q.Rn < 0.5)  # (N,)
        last = np.maximum.accumulate(np.where(wrote, self._rows, -1))  # (N,) last writer <= i
        prev = np.concatenate(([-1], last[:-1]))  # (N,) last writer < i
        return np.where(prev >= 0, rnd.Mr[prev], q.mu)

    def _force(self, q, rnd) -> np.ndarray:
        """Return the gravitational force of Eq. 25, (N,): Fg of Eq. 6."""
        return q.Fg

    def _explore(self, q, rnd) -> np.ndarray:
        """Branch A, the velocity and gravity move (Eqs. 13-22, 25): (N, D)."""
        X = self.X
        L = self._orbital_speed(q, rnd)[:, None]  # (N, 1) Eq. 15
        Umask = rnd.Umask  # (N, D) Eq. 17
        jitter = ((1 - q.Rn) * rnd.F1)[:, None] * rnd.u_vec  # (N, D)
        # Eq. 13a, near the sun. The code tests Rn < 0.5 (the paper writes <= 0.5).
        l_ = L * rnd.Mr[:, None] * Umask  # (N, D) Eq. 14
        Mv = rnd.r_Mv[:, None] * (1 - rnd.rd) + rnd.rd  # (N, D) Eq. 20
        l1 = L * Mv * ~Umask  # (N, D) Eq. 19
        V_near = (
            l_ * (2 * rnd.u[:, None] * X - q.Xa)
            + l1 * (q.Xb - q.Xa)
            + jitter * rnd.U1 * self._span
        )
        # Eq. 13b, far from the sun; (u2 ub - lb), not u2 (ub - lb): the code's form.
        V_far = (rnd.u1[:, None] * L) * (q.Xa - X) + jitter * rnd.U2[:, None] * (
            rnd.u2[:, None] * self.ub - self.lb
        )
        V = np.where((q.Rn < 0.5)[:, None], V_near, V_far)  # (N, D) Eq. 13
        F = self._force(q, rnd)  # (N,)
        return X + rnd.F2[:, None] * V + (F + np.abs(rnd.n))[:, None] * Umask * q.diff  # Eq. 25

    def _exploit_terms(self, q, rnd):
        """
        Branch B pieces (Eqs. 26-27): the mean Xm (N, D) and the step h (Xm - Xa) (N, D).

        The code puts X_b in the mean and subtracts X_a; the paper swaps them (same law).
        """
        h = np.exp(-q.eta * rnd.n_h)  # (N,) Eq. 27
        Xm = (self.X + self.best_x + q.Xb) / 3  # (N, D)
        return Xm, h[:, None] * (Xm - q.Xa)

    def _exploit(self, q, rnd) -> np.ndarray:
        """Branch B, the distance-to-sun update (Eq. 26): (N, D)."""
        Xm, step = self._exploit_terms(q, rnd)
        return np.where(rnd.U1, self.X, Xm + step)  # U1 X + (1 - U1)(Xm + step)

    def _repair(self, Xc: np.ndarray, rnd) -> np.ndarray:
        """Per planet, a coin: re-draw out-of-range coordinates uniformly, else clip (§1.7)."""
        lb, ub = self.lb, self.ub
        redraw = ((Xc < lb) | (Xc > ub)) & rnd.redraw[:, None]  # (N, D)
        Xc = np.minimum(np.maximum(Xc, lb), ub)
        np.copyto(Xc, lb + rnd.u_box * self._span, where=redraw)
        return Xc

    def _select(self, Xc: np.ndarray, fc: np.ndarray) -> None:
        """Strict elitism (Eq. 30): a planet moves only if its candidate is better."""
        acc = fc < self.fit  # (N,)
        np.copyto(self.X, Xc, where=acc[:, None])
        np.copyto(self.fit, fc, where=acc)


def _minmax(Q: np.ndarray) -> np.ndarray:
    """Min-max normalise each row across the population (Eq. 24), eps-guarded: (k, N)."""
    lo = Q.min(axis=1, keepdims=True)
    return (Q - lo) / (Q.max(axis=1, keepdims=True) - lo + EPS)
