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
Behaviour of the optimisers (no ROS): determinism, budget, stopping, quality, ablations.

Section marks (§N.M) and equation numbers refer to docs/ALGORITHMS.md.
"""

import math
import re
from types import SimpleNamespace
import warnings

from grkoa_planner.planning.optimizers import (
    ALGORITHM_NAMES,
    hyper_parameters,
    KOA,
    make_optimizer,
    OPTIMIZERS,
    PSO,
    VARIANTS,
)
from grkoa_planner.planning.optimizers.grkoa import mantegna_sigma
import numpy as np
import pytest

D = 15
N, K = 30, 50


def sphere(X):
    """Sphere with its optimum shifted to 17 in every coordinate: (n, D) -> (n,)."""
    return ((X - 17.0) ** 2).sum(axis=1)


def rastrigin(X):
    """Rastrigin with its optimum shifted to 1.3 in every coordinate: (n, D) -> (n,)."""
    Z = X - 1.3
    return 10.0 * D + (Z * Z - 10.0 * np.cos(2 * np.pi * Z)).sum(axis=1)


PROBLEMS = {'sphere': (sphere, -100.0, 100.0), 'rastrigin': (rastrigin, -5.12, 5.12)}


def run(
    name,
    seed=0,
    problem='sphere',
    population=N,
    iterations=K,
    callback=None,
    objective=None,
    **hyper,
):
    f, lo, hi = PROBLEMS[problem]
    return make_optimizer(name, **hyper).minimize(
        objective or f,
        np.full(D, lo),
        np.full(D, hi),
        population,
        iterations,
        np.random.default_rng(seed),
        callback=callback,
    )


def same_run(a, b):
    return (
        np.array_equal(a.history, b.history)
        and np.array_equal(a.x, b.x)
        and a.fun == b.fun
        and a.evaluations == b.evaluations
    )


# ---- contract shared by every algorithm --------------------------------------------------
@pytest.mark.parametrize('name', ALGORITHM_NAMES)
def test_same_seed_same_run_bit_for_bit(name):
    a = run(name, seed=7)
    b = run(name, seed=7)
    assert same_run(a, b)
    opt = make_optimizer(name)  # a reused instance starts afresh
    f, lo, hi = PROBLEMS['sphere']
    for _ in range(2):
        c = opt.minimize(f, np.full(D, lo), np.full(D, hi), N, K, np.random.default_rng(7))
        assert same_run(a, c)


@pytest.mark.parametrize('name', ALGORITHM_NAMES)
def test_different_seed_different_run(name):
    a, b = run(name, seed=1), run(name, seed=2)
    assert not np.array_equal(a.x, b.x)
    assert not np.array_equal(a.history, b.history)


@pytest.mark.parametrize('name', ALGORITHM_NAMES)
def test_budget_history_and_box(name):
    batches = []
    lb, ub = np.full(D, -100.0), np.full(D, 100.0)

    def objective(X):
        batches.append(X.copy())
        return ((X - 150.0) ** 2).sum(axis=1)  # optimum outside the box: bounds are hit

    res = make_optimizer(name).minimize(objective, lb, ub, N, K, np.random.default_rng(0))
    assert res.evaluations == N * (K + 1)
    assert [b.shape for b in batches] == [(N, D)] * (K + 1)
    assert res.iterations == K and not res.stopped
    assert res.history.shape == (K + 1,)
    assert np.all(np.diff(res.history) <= 0)
    assert res.history[-1] == res.fun == objective(res.x[None])[0]
    assert res.history[0] > res.history[-1]
    every = np.concatenate(batches)
    assert np.all(np.isfinite(every)) and np.all(every >= lb) and np.all(every <= ub)


@pytest.mark.parametrize('name', ALGORITHM_NAMES)
def test_callback_stops_the_run(name):
    seen = []

    def callback(k, best):
        seen.append((k, best))
        return k == 3

    res = run(name, callback=callback)
    assert res.iterations == 3 and res.stopped
    assert res.evaluations == N * 4
    assert [k for k, _ in seen] == [0, 1, 2, 3]
    assert [b for _, b in seen] == list(res.history)


@pytest.mark.parametrize('name', ALGORITHM_NAMES)
def test_equal_costs_give_no_nan(name):
    """All costs equal makes KOA's mass sum S zero: the eps guards must hold (§1.9-3)."""
    batches = []

    def flat(X):
        batches.append(X.copy())
        return np.zeros(len(X))

    with warnings.catch_warnings():
        warnings.simplefilter('error', RuntimeWarning)
        res = run(name, objective=flat, iterations=10)
    assert res.fun == 0.0
    assert np.all(np.isfinite(np.concatenate(batches)))


# ---- quality: pop 30 x 50 iterations, median final cost over 10 seeds ------------------
# Measured medians over seeds 0-9 (numpy 2.4 / scipy 1.17), in the comment of each row.
# Sphere: bound = 2x the measured median, rounded up. Random search with the same budget
# (30 x 51 points) has a 10-seed median of 15 200-18 800, so every bound is 10x below it.
SPHERE_BOUND = {
    'grkoa': 1500.0,  # 754.9
    'koa': 400.0,  # 190.1
    'pso': 200.0,  # 89.3
    'woa': 500.0,  # 232.2
    'grkoa-no-gravity': 1200.0,  # 597.6
    'grkoa-no-levy': 1000.0,  # 475.3
    'grkoa-no-pso': 850.0,  # 422.0
    'koa-matlab': 1500.0,  # 755.5
}
# Rastrigin: 2x would not beat random search (10-seed median 133-162 at the same budget),
# so bound = 1.3x the measured median, rounded up to 5; all bounds are below 133.
RASTRIGIN_BOUND = {
    'grkoa': 110.0,  # 82.0
    'koa': 95.0,  # 69.8
    'pso': 90.0,  # 66.6
    'woa': 105.0,  # 77.2
    'grkoa-no-gravity': 120.0,  # 88.7
    'grkoa-no-levy': 95.0,  # 69.9
    'grkoa-no-pso': 115.0,  # 88.1
    'koa-matlab': 115.0,  # 85.0
}


@pytest.mark.parametrize('name', ALGORITHM_NAMES)
@pytest.mark.parametrize(
    'problem, bounds', [('sphere', SPHERE_BOUND), ('rastrigin', RASTRIGIN_BOUND)]
)
def test_quality_on_shifted_problems(name, problem, bounds):
    median = np.median([run(name, seed=s, problem=problem).fun for s in range(10)])
    assert median < bounds[name], f'{name} on {problem}: median {median:.2f}'


# ---- GRKOA ablations and KOA variants ----------------------------------------------------
@pytest.mark.parametrize('mu_bug', [False, True])
@pytest.mark.parametrize('seed', [0, 1, 2])
def test_grkoa_with_all_switches_off_is_koa(seed, mu_bug):
    koa = run('koa', seed=seed, reference_mu_bug=mu_bug)
    off = run('grkoa', seed=seed, reference_mu_bug=mu_bug, gravity=False, levy=False, pso=False)
    assert same_run(koa, off)


@pytest.mark.parametrize('switch', ['gravity', 'levy', 'pso'])
def test_each_grkoa_switch_changes_the_run(switch):
    only = {s: s == switch for s in ('gravity', 'levy', 'pso')}
    assert not same_run(run('grkoa', **only), run('koa'))
    assert not same_run(run('grkoa', **{switch: False}), run('grkoa'))


@pytest.mark.parametrize(
    'hyper',
    [
        {'partner_mode': 'mean'},
        {'literal_brackets': True},
        {'levy_scale': 0.001},
        {'vmax_frac': 0.05},
    ],
)
def test_grkoa_options_change_the_run(hyper):
    assert not same_run(run('grkoa', **hyper), run('grkoa'))


def test_literal_brackets_act_without_pso():
    assert not same_run(
        run('grkoa', gravity=False, levy=False, pso=False, literal_brackets=True), run('koa')
    )


def test_koa_mu_bug_changes_the_run():
    assert not same_run(run('koa', reference_mu_bug=True), run('koa'))
    assert same_run(run('koa-matlab'), run('koa', reference_mu_bug=True))


@pytest.mark.parametrize('hyper', [{'l_mode': 'paper'}, {'per_dim_random': False}, {'b': 0.5}])
def test_woa_options_change_the_run(hyper):
    assert not same_run(run('woa', **hyper), run('woa'))


@pytest.mark.parametrize('seed', range(5))
def test_overwritten_mu_matches_the_sequential_loop(seed):
    """The vectorised §1.9-1 emulation equals the MATLAB loop's running overwrite of mu."""
    rng = np.random.default_rng(seed)
    n = 12
    koa = KOA(reference_mu_bug=True)
    koa._rows = np.arange(n)
    rnd = SimpleNamespace(isB=rng.random(n) < 0.5, Mr=rng.random(n))
    q = SimpleNamespace(Rn=rng.random(n), mu=0.05)
    expected, mu = [], q.mu
    for i in range(n):
        expected.append(mu)  # L_i is computed before the overwrite
        if not rnd.isB[i] and q.Rn[i] < 0.5:
            mu = rnd.Mr[i]
    assert np.array_equal(koa._overwritten_mu(q, rnd), expected)


@pytest.mark.parametrize('name', ['koa', 'grkoa'])
def test_koa_elitism_never_worsens_a_planet(name):
    opt = make_optimizer(name)
    fits = []

    def callback(k, best):
        fits.append(opt.fit.copy())

    f, lo, hi = PROBLEMS['rastrigin']
    opt.minimize(
        f, np.full(D, lo), np.full(D, hi), N, K, np.random.default_rng(0), callback=callback
    )
    steps = np.diff(np.array(fits), axis=0)  # (K, N)
    assert np.all(steps <= 0) and np.any(steps < 0)


def test_mantegna_sigma():
    assert mantegna_sigma(1.5) == pytest.approx(0.696575, abs=1e-6)
    assert mantegna_sigma(1.0) == pytest.approx(1.0)


# ---- equation-level conformance: the vectorised sweep against a loop over the spec -------
EPS = np.finfo(float).eps


def _clip(x, lo, hi):
    return np.minimum(np.maximum(x, lo), hi)


def spec_candidates(opt, k, rnd):
    """One KOA/GRKOA sweep planet by planet (§1.3-1.6, §2): candidates (N, D), new Vp."""
    X, fit, e, T, Xs, fs = opt.X, opt.fit, opt.e, opt.T, opt.best_x, opt.best_f
    n, K, lb, ub = opt.N, opt.K, opt.lb, opt.ub
    gravity, levy, pso = (getattr(opt, s, False) for s in ('gravity', 'levy', 'pso'))
    mu = opt.mu0 * math.exp(-opt.gamma * k / K)  # Eq. 12
    worst = max(fit)  # Eq. 11
    R = [math.dist(Xs, X[i]) for i in range(n)]  # Eq. 7
    S = sum(fit[i] - worst for i in range(n)) or EPS
    MS = [rnd.r_MS[i] * (fs - worst) / S for i in range(n)]  # Eq. 8
    m = [(fit[i] - worst) / S for i in range(n)]  # Eq. 9

    def norm(v):  # Eq. 24
        return [(x - min(v)) / (max(v) - min(v) + EPS) for x in v]

    Rn, MSn, mn = norm(R), norm(MS), norm(m)
    if gravity:
        dmax = max(math.dist(X[p], X[q]) for p in range(n) for q in range(n) if p != q)

        def Fgp(i, j, r2):  # §2.1, signed
            dn = math.dist(X[i], X[j]) / dmax
            f = 0.5 * (e[i] + e[j]) * mu * mn[i] * mn[j] / (dn**2 + EPS) + r2
            return f if R[j] <= R[i] else -f

    mu_seen = mu  # the MATLAB loop's mu variable (§1.9-1)
    out = np.empty_like(X)
    Vp = opt.Vp.copy() if pso else None  # only exploiting planets update it
    for i in range(n):
        a, b = rnd.a[i], rnd.b[i]
        U1 = rnd.rd[i] < rnd.r[i]  # Eq. 21
        if rnd.isB[i]:  # branch B
            period = K * n / opt.Tc
            a2 = -1 - ((k * n + i) % period) / period  # Eq. 29
            eta = (a2 - 1) * rnd.r_eta[i] + 1  # Eq. 28
            h = math.exp(-eta * rnd.n_h[i])  # Eq. 27
            Xm = (X[i] + Xs + X[b]) / 3
            if getattr(opt, 'literal_brackets', False):
                x = U1 * X[i] + (1 - U1) * Xm + h * (Xm - X[a])
            else:
                x = U1 * X[i] + (1 - U1) * (Xm + h * (Xm - X[a]))  # Eq. 26
            if pso:  # §2.3
                w = opt.w_max - (k + 1) * (opt.w_max - opt.w_min) / K
                r1, r2 = rnd.r_pso[0][i], rnd.r_pso[1][i]
                v = w * opt.Vp[i] + opt.c1 * r1 * (opt.P[i] - X[i]) + opt.c2 * r2 * (Xs - X[i])
                Vp[i] = _clip(v, -opt.vmax_frac * (ub - lb), opt.vmax_frac * (ub - lb))
                x = x + Vp[i]
        else:  # branch A
            Fg = e[i] * mu * MSn[i] * mn[i] / (Rn[i] ** 2 + EPS) + rnd.r1[i]  # Eq. 6
            if gravity and opt.partner_mode == 'single':
                Fg += Fgp(i, rnd.j[i], rnd.r2[i])
            elif gravity:
                Fg += sum(Fgp(i, j, rnd.r2[i, j]) for j in range(n) if j != i) / (n - 1)
            a1 = rnd.r_a1[i] * (T[i] ** 2 * mu * (MS[i] + m[i]) / (4 * math.pi**2)) ** (1 / 3)
            mu_L = mu_seen if opt.reference_mu_bug else mu
            L = math.sqrt(mu_L * (MS[i] + m[i]) * abs(2 / (R[i] + EPS) - 1 / (a1 + EPS)))
            Umask = rnd.rd[i] > rnd.r_U[i]  # Eq. 17
            if Rn[i] < 0.5:  # Eq. 13a
                Mr = rnd.r_Mr[i] * (1 - rnd.r[i]) + rnd.r[i]  # Eq. 16
                Mv = rnd.r_Mv[i] * (1 - rnd.rd[i]) + rnd.rd[i]  # Eq. 20
                V = (
                    L * Mr * Umask * (2 * rnd.u[i] * X[i] - X[a])
                    + L * Mv * (1 - Umask) * (X[b] - X[a])
                    + (1 - Rn[i]) * rnd.F1[i] * U1 * rnd.u_vec[i] * (ub - lb)
                )
                mu_seen = Mr
            else:  # Eq. 13b
                V = rnd.u1[i] * L * (X[a] - X[i]) + (1 - Rn[i]) * rnd.F1[i] * rnd.U2[
                    i
                ] * rnd.u_vec[i] * (rnd.u2[i] * ub - lb)
            x = X[i] + rnd.F2[i] * V + (Fg + abs(rnd.n[i])) * Umask * (Xs - X[i])  # Eq. 25
            if levy:  # §2.2
                u, v = rnd.levy_uv[0][i], rnd.levy_uv[1][i]
                sigma = mantegna_sigma(opt.levy_beta)
                x = x + opt.levy_scale * sigma * u / np.abs(v) ** (1 / opt.levy_beta) * (ub - lb)
        out[i] = x
    return out, Vp


def spec_repair(opt, Xc, rnd):
    """§1.7 planet by planet: re-draw out-of-range coordinates, or clip."""
    out = Xc.copy()
    for i in range(opt.N):
        for j in range(opt.D):
            if not opt.lb[j] <= Xc[i, j] <= opt.ub[j]:
                out[i, j] = (
                    opt.lb[j] + rnd.u_box[i, j] * (opt.ub[j] - opt.lb[j])
                    if rnd.redraw[i]
                    else _clip(Xc[i, j], opt.lb[j], opt.ub[j])
                )
    return out


@pytest.mark.parametrize(
    'name, hyper',
    [
        ('koa', {}),
        ('koa', {'reference_mu_bug': True}),
        ('grkoa', {}),
        ('grkoa', {'partner_mode': 'mean'}),
        ('grkoa', {'literal_brackets': True}),
        ('grkoa', {'reference_mu_bug': True, 'levy_beta': 1.2}),
    ],
)
@pytest.mark.parametrize('k', [4, 30])
def test_koa_sweep_matches_a_loop_over_the_spec(name, hyper, k):
    opt = make_optimizer(name, **hyper)
    f, lo, hi = PROBLEMS['rastrigin']
    opt.minimize(
        f,
        np.full(D, lo),
        np.full(D, hi),
        N,
        K,
        np.random.default_rng(3),
        callback=lambda it, best: it == k,
    )
    rnd = opt._draw()
    q = opt._sun_quantities(k, rnd)
    expected, Vp = spec_candidates(opt, k, rnd)
    got = np.where(rnd.isB[:, None], opt._exploit(q, rnd), opt._explore(q, rnd))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)
    if getattr(opt, 'pso', False):
        np.testing.assert_allclose(opt.Vp, Vp, rtol=1e-12, atol=1e-12)
    assert not np.all((got >= opt.lb) & (got <= opt.ub))  # the repair has work to do
    np.testing.assert_array_equal(opt._repair(got.copy(), rnd), spec_repair(opt, got, rnd))


def test_koa_coins_are_fair():
    opt = KOA()
    opt.N, opt.D, opt.rng = 20000, 2, np.random.default_rng(0)
    rnd = opt._draw()
    for coin in (rnd.isB, rnd.redraw, rnd.U2, rnd.F1 > 0, rnd.F2 > 0, rnd.U1, rnd.Umask):
        assert abs(np.mean(coin) - 0.5) < 0.02
    assert set(np.unique(rnd.F1)) == {-1.0, 1.0} and set(np.unique(rnd.F2)) == {-1.0, 1.0}
    assert np.all((rnd.Mr >= rnd.r) & (rnd.Mr <= 1))  # Eq. 16: Mr in [r, 1]


def recorded(f, batches):
    def objective(X):
        batches.append(X.copy())
        return f(X)

    return objective


def box_problem(n=6, d=3):
    lb, ub = np.full(d, -1.0), np.full(d, 1.0)
    return n, d, lb, ub, lambda X: ((X - 1.5) ** 2).sum(axis=1)  # optimum outside the box


def test_pso_matches_a_loop_over_the_spec():
    n, d, lb, ub, f = box_problem()
    iterations, batches = 6, []
    PSO().minimize(recorded(f, batches), lb, ub, n, iterations, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    X = lb + rng.random((n, d)) * (ub - lb)
    V, P, fP = np.zeros((n, d)), X.copy(), f(X)
    expected, vmax = [X.copy()], 0.2 * (ub - lb)
    for k in range(iterations):
        G = P[np.argmin(fP)]
        w = 0.9 - (k + 1) * (0.9 - 0.4) / iterations  # §4.1
        r1, r2 = rng.random((2, n, d))
        for i in range(n):
            for j in range(d):
                v = (
                    w * V[i, j]
                    + 2 * r1[i, j] * (P[i, j] - X[i, j])
                    + 2 * r2[i, j] * (G[j] - X[i, j])
                )
                v = _clip(v, -vmax[j], vmax[j])
                x = X[i, j] + v
                if not lb[j] <= x <= ub[j]:
                    x, v = _clip(x, lb[j], ub[j]), -v  # clip + mirror
                X[i, j], V[i, j] = x, v
        fx = f(X)
        better = fx < fP
        P[better], fP[better] = X[better], fx[better]
        expected.append(X.copy())
    assert np.any(X == ub)
    for got, want in zip(batches, expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('hyper', [{}, {'l_mode': 'paper'}, {'per_dim_random': False}, {'b': 0.7}])
def test_woa_matches_a_loop_over_the_spec(hyper):
    n, d, lb, ub, f = box_problem()
    iterations, batches = 6, []
    opt = make_optimizer('woa', **hyper)
    opt.minimize(recorded(f, batches), lb, ub, n, iterations, np.random.default_rng(5))
    rng = np.random.default_rng(5)
    X = lb + rng.random((n, d)) * (ub - lb)
    fX = f(X)
    best, fbest = X[np.argmin(fX)].copy(), fX.min()
    expected = [X.copy()]
    for it in range(iterations):
        a, a2 = 2 - 2 * it / iterations, -1 - it / iterations  # §3.1, §3.2
        r1, r2, p, ul = rng.random((4, n))
        idx = (
            rng.integers(n, size=(n, d))
            if opt.per_dim_random
            else np.repeat(rng.integers(n, size=n)[:, None], d, axis=1)
        )
        new = np.empty_like(X)
        for i in range(n):
            A, C = 2 * a * r1[i] - a, 2 * r2[i]  # Eqs. 2.3-2.4
            l_ = (a2 - 1) * ul[i] + 1 if opt.l_mode == 'reference' else 2 * ul[i] - 1
            for j in range(d):
                if p[i] < 0.5 and abs(A) < 1:  # Eqs. 2.1-2.2
                    x = best[j] - A * abs(C * best[j] - X[i, j])
                elif p[i] < 0.5:  # Eqs. 2.7-2.8
                    xr = X[idx[i, j], j]
                    x = xr - A * abs(C * xr - X[i, j])
                else:  # Eq. 2.5
                    x = (
                        abs(best[j] - X[i, j]) * math.exp(opt.b * l_) * math.cos(2 * math.pi * l_)
                        + best[j]
                    )
                new[i, j] = _clip(x, lb[j], ub[j])
        X = new
        fX = f(X)
        if fX.min() < fbest:
            best, fbest = X[np.argmin(fX)].copy(), fX.min()
        expected.append(X.copy())
    for got, want in zip(batches, expected, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


# ---- registry and hyper-parameter validation -----------------------------------------------
def test_registry_names():
    assert set(OPTIMIZERS) == {'grkoa', 'koa', 'pso', 'woa'}
    assert ALGORITHM_NAMES[:4] == tuple(OPTIMIZERS)
    assert set(ALGORITHM_NAMES[4:]) == set(VARIANTS)


@pytest.mark.parametrize('name', ALGORITHM_NAMES)
def test_hyper_parameters_are_the_defaults(name):
    defaults = hyper_parameters(name)
    opt = make_optimizer(name)
    assert all(getattr(opt, key) == value for key, value in defaults.items())
    assert same_run(run(name, **defaults), run(name))


def test_variant_settings_and_overrides():
    assert hyper_parameters('grkoa-no-gravity')['gravity'] is False
    assert hyper_parameters('grkoa')['gravity'] is True
    assert make_optimizer('grkoa-no-levy').levy is False
    assert make_optimizer('grkoa-no-levy', levy=True).levy is True
    assert make_optimizer('koa-matlab').reference_mu_bug is True
    assert same_run(run('grkoa-no-pso', pso=True), run('grkoa'))


@pytest.mark.parametrize('name', ['nope', '', 'GRKOA', None, 3])
def test_unknown_algorithm_is_named(name):
    with pytest.raises(ValueError, match=re.escape(f'algorithm={name!r}')):
        make_optimizer(name)
    with pytest.raises(ValueError, match=re.escape(f'algorithm={name!r}')):
        hyper_parameters(name)


BAD_HYPER = [
    ('koa', 'mu0', 0.0),
    ('koa', 'mu0', float('nan')),
    ('koa', 'mu0', '0.1'),
    ('koa', 'mu0', True),
    ('koa', 'gamma', -1.0),
    ('koa', 'Tc', 0),
    ('koa', 'Tc', 2.5),
    ('koa', 'reference_mu_bug', 1),
    ('grkoa', 'gravity', 'yes'),
    ('grkoa', 'partner_mode', 'sum'),
    ('grkoa', 'levy_beta', 2.0),
    ('grkoa', 'levy_beta', 0.0),
    ('grkoa', 'levy_scale', -0.01),
    ('grkoa', 'vmax_frac', 0.0),
    ('grkoa', 'w_min', 0.95),
    ('grkoa', 'c1', float('inf')),
    ('grkoa', 'literal_brackets', None),
    ('grkoa', 'mu0', -0.1),
    ('grkoa-no-pso', 'pso', 'no'),
    ('koa-matlab', 'reference_mu_bug', 'True'),
    ('pso', 'w_max', -1.0),
    ('pso', 'w_min', 1.0),
    ('pso', 'c2', '2'),
    ('pso', 'vmax_frac', float('inf')),
    ('woa', 'b', 0.0),
    ('woa', 'l_mode', 'uniform'),
    ('woa', 'per_dim_random', 'True'),
]


@pytest.mark.parametrize('name, field, value', BAD_HYPER)
def test_bad_hyper_parameter_is_named_with_its_value(name, field, value):
    with pytest.raises(ValueError, match=re.escape(f'{field}={value!r}')):
        make_optimizer(name, **{field: value})


@pytest.mark.parametrize(
    'name, field',
    [
        ('koa', 'lambda_'),
        ('grkoa', 'alpha'),
        ('pso', 'inertia'),
        ('woa', 'a'),
        ('grkoa-no-levy', 'levy_step'),
    ],
)
def test_unknown_hyper_parameter_is_named(name, field):
    with pytest.raises(ValueError, match=re.escape(f"unknown hyper-parameter(s) ['{field}']")):
        make_optimizer(name, **{field: 1.0})


# ---- update_order='sequential': the reference code's planet loop ---------------------------
def reference_koa(f, lb, ub, n, K, seed, mu_bug=False, mu0=0.1, gamma=15.0, Tc=3):
    """
    KOA as the authors' MATLAB code runs it, transcribed loop for loop.

    Per sweep: worst, R, masses, their normalisations, Fg and a1 from the sweep-start
    population; then planet by planet, in place: the move reads the current X[a], X[b] and
    sun, the candidate is repaired, evaluated, kept if better, and the sun updated at once.
    The random numbers are drawn per sweep, in the layout KOA._draw uses, and read per
    planet. Returns (best x, best f, history).
    """
    rng = np.random.default_rng(seed)
    D = lb.size
    X = lb + rng.random((n, D)) * (ub - lb)
    e = rng.random(n)
    T = np.abs(rng.standard_normal(n))
    fit = [float(f(X[[i]])[0]) for i in range(n)]
    best = int(np.argmin(fit))
    Xs, fs = X[best].copy(), fit[best]
    history = [fs]
    for k in range(K):
        u = rng.random(18 * n + 4 * n * D)
        m = 18 * n  # the scalars' draws, then the vectors'
        scalars, vectors = u[:m], u[m:]
        (r_MS, r1, r_a1, r_eta, r, b1, b2, f1, r_Mr, r_Mv, u_s, g1, g2, u1, u2, f2, p1, p2) = (
            scalars.reshape(18, n)
        )
        rd, r_U, u_vec, u_box = vectors.reshape(4, n, D)
        n_h, n_n = rng.standard_normal((2, n))
        A, B = rng.integers(n, size=(2, n))
        mu = mu0 * math.exp(-gamma * k / K)
        worst = max(fit)
        S = sum(fi - worst for fi in fit) or EPS
        MS = [r_MS[i] * (fs - worst) / S for i in range(n)]
        m = [(fit[i] - worst) / S for i in range(n)]
        R = [math.dist(Xs, X[i]) for i in range(n)]

        def norm(v):
            return [(x - min(v)) / (max(v) - min(v) + EPS) for x in v]

        Rn, MSn, mn = norm(R), norm(MS), norm(m)
        Fg = [e[i] * mu * MSn[i] * mn[i] / (Rn[i] ** 2 + EPS) + r1[i] for i in range(n)]
        a1 = [
            r_a1[i] * (T[i] ** 2 * mu * (MS[i] + m[i]) / (4 * math.pi**2)) ** (1 / 3)
            for i in range(n)
        ]
        M = mu  # the code's mu variable (§1.9-1)
        for i in range(n):
            a, b = A[i], B[i]
            U1 = rd[i] < r[i]
            if b1[i] < b2[i]:  # distance to the sun (Eq. 26)
                period = K * n / Tc
                a2 = -1 - ((k * n + i) % period) / period
                eta = (a2 - 1) * r_eta[i] + 1
                h = math.exp(-eta * n_h[i])
                Xm = (X[b] + Xs + X[i]) / 3
                x = X[i] * U1 + (Xm + h * (Xm - X[a])) * (1 - U1)
            else:  # velocity and gravity (Eq. 25)
                F = 1.0 if f1[i] < 0.5 else -1.0
                L = math.sqrt(
                    (M if mu_bug else mu)
                    * (MS[i] + m[i])
                    * abs(2 / (R[i] + EPS) - 1 / (a1[i] + EPS))
                )
                U = rd[i] > r_U[i]
                if Rn[i] < 0.5:
                    Mr = r_Mr[i] * (1 - r[i]) + r[i]
                    M = Mr
                    Mv = r_Mv[i] * (1 - rd[i]) + rd[i]
                    V = (
                        L * Mr * U * (2 * u_s[i] * X[i] - X[a])
                        + L * Mv * (1 - U) * (X[b] - X[a])
                        + (1 - Rn[i]) * F * U1 * u_vec[i] * (ub - lb)
                    )
                else:
                    U2 = 1.0 if g1[i] > g2[i] else 0.0
                    V = u1[i] * L * (X[a] - X[i]) + (1 - Rn[i]) * F * U2 * u_vec[i] * (
                        u2[i] * ub - lb
                    )
                F = 1.0 if f2[i] < 0.5 else -1.0
                x = X[i] + V * F + (Fg[i] + abs(n_n[i])) * U * (Xs - X[i])
            out = (x < lb) | (x > ub)
            x = np.where(out & (p1[i] < p2[i]), lb + u_box[i] * (ub - lb), _clip(x, lb, ub))
            fx = float(f(x[None])[0])
            if fx < fit[i]:
                X[i], fit[i] = x, fx
                if fx < fs:
                    Xs, fs = x.copy(), fx
        history.append(fs)
    return Xs, fs, np.array(history)


@pytest.mark.parametrize('mu_bug', [False, True])
@pytest.mark.parametrize('seed', [0, 5])
def test_sequential_koa_matches_the_reference_loop(mu_bug, seed):
    lb, ub = np.full(4, -100.0), np.full(4, 100.0)

    def f(X):
        return ((X - 17.0) ** 2).sum(axis=1)

    x, fx, history = reference_koa(f, lb, ub, 8, 12, seed, mu_bug=mu_bug)
    res = KOA(update_order='sequential', reference_mu_bug=mu_bug).minimize(
        f, lb, ub, 8, 12, np.random.default_rng(seed)
    )
    np.testing.assert_allclose(res.history, history, rtol=1e-9)
    np.testing.assert_allclose(res.x, x, rtol=1e-9)
    assert res.evaluations == 8 * 13
    snapshot = KOA(reference_mu_bug=mu_bug).minimize(f, lb, ub, 8, 12, np.random.default_rng(seed))
    assert not np.array_equal(snapshot.history, res.history)  # the order matters


@pytest.mark.parametrize('name', ['koa', 'grkoa', 'grkoa-no-pso'])
def test_sequential_is_deterministic_per_seed(name):
    a = run(name, seed=4, iterations=10, update_order='sequential')
    b = run(name, seed=4, iterations=10, update_order='sequential')
    c = run(name, seed=5, iterations=10, update_order='sequential')
    assert same_run(a, b)
    assert not np.array_equal(a.history, c.history)
    assert a.evaluations == N * 11
    assert not same_run(a, run(name, seed=4, iterations=10))


@pytest.mark.parametrize(
    'name,hyper', [('koa', {}), ('grkoa', {}), ('grkoa', {'partner_mode': 'mean'})]
)
def test_sequential_sweep_stops_between_planets(name, hyper):
    """A stop inside a sequential sweep ends the run after the planet then moving."""
    f, lo, hi = PROBLEMS['sphere']
    lb, ub = np.full(D, lo), np.full(D, hi)

    def go(should_stop=None):
        return make_optimizer(name, update_order='sequential', **hyper).minimize(
            f, lb, ub, N, 6, np.random.default_rng(3), should_stop=should_stop
        )

    polls = []

    def stop_at_planet_8_of_sweep_3():
        polls.append(1)
        return len(polls) > 2 * N + 7

    full, never = go(), go(lambda: False)
    assert same_run(full, never)  # polling alone changes nothing, bit for bit
    stopped = go(stop_at_planet_8_of_sweep_3)
    assert stopped.stopped and stopped.iterations == 2
    assert stopped.evaluations == N * 3 + 7  # init, two sweeps, seven planets of the third
    assert len(stopped.history) == 3  # the completed sweeps only
    assert np.array_equal(stopped.history, full.history[:3])
    assert stopped.fun <= stopped.history[-1] and f(stopped.x[None])[0] == stopped.fun


def test_update_order_is_validated():
    with pytest.raises(ValueError, match='update_order'):
        KOA(update_order='random')
    assert hyper_parameters('grkoa')['update_order'] == 'snapshot'
