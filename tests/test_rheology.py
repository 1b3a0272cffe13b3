"""The rheology law (nnsph.rheology): every regime against its textbook formula, the limits, the cap, the
bi-viscosity switch, the shear-rate invariant, and the array versions against the scalar one."""

import math

import numba
import numpy as np
import pytest

from nnsph import rheology as R
from nnsph.case import Phase
from nnsph.errors import NnsphError

INF = math.inf
GD = np.geomspace(1e-6, 1e6, 241)          # shear rates where the naive formula is accurate


def eta(g, K, ty=0.0, m=0.0, n=1.0, tmax=0.0, bm=0.0, cap=INF):
    return R.eta_app(g, K, ty, m, n, tmax, bm, cap)


def naive_hbp(g, K, ty, m, n):
    """The textbook formula evaluated directly (fine where m·γ̇ is not tiny)."""
    return K * g ** (n - 1) + ty * (1 - np.exp(-m * g)) / g


# -- regimes -------------------------------------------------------------------------------------------------

def test_newtonian_is_constant_including_rest():
    for g in [0.0, 1e-300, 1e-8, 1.0, 1e8]:
        assert eta(g, 2.5e-3) == 2.5e-3
        assert eta(g, 2.5e-3, ty=0.0, m=10.0) == 2.5e-3
    assert R.stress(3.0, 2.5e-3, 0, 0, 1, 0, 0, INF) == pytest.approx(7.5e-3, rel=1e-15)
    assert R.stress(-3.0, 2.5e-3, 0, 0, 1, 0, 0, INF) == pytest.approx(-7.5e-3, rel=1e-15)  # odd


@pytest.mark.parametrize("n", [0.4, 0.5, 1.5, 2.0])
def test_power_law_thinning_and_thickening(n):
    K = 0.02
    got = np.array([eta(g, K, n=n) for g in GD])
    np.testing.assert_allclose(got, K * GD ** (n - 1), rtol=1e-14)
    # rest limits: divergent (thinning) or zero (thickening)
    assert eta(0.0, K, n=n) == (INF if n < 1 else 0.0)
    # monotone in the expected direction
    d = np.diff(got)
    assert np.all(d < 0) if n < 1 else np.all(d > 0)


@pytest.mark.parametrize("n", [1.0, 0.5, 1.5])
@pytest.mark.parametrize("m", [1.0, 10.0, 300.0])
def test_hbp_matches_textbook_formula(n, m):
    K, ty = 0.1, 0.04
    sel = m * GD > 1e-3
    got = np.array([eta(g, K, ty, m, n) for g in GD[sel]])
    np.testing.assert_allclose(got, naive_hbp(GD[sel], K, ty, m, n), rtol=1e-12)
    tau = np.array([R.stress(g, K, ty, m, n, 0, 0, INF) for g in GD[sel]])
    np.testing.assert_allclose(tau, K * GD[sel] ** n + ty * (1 - np.exp(-m * GD[sel])), rtol=1e-12)
    assert np.all(np.diff(tau) > 0), "T(γ̇) must be strictly increasing"


def test_bingham_papanastasiou_rest_value_and_small_rate_series():
    K, ty, m = 0.1, 0.04, 10.0
    assert eta(0.0, K, ty, m) == K + m * ty
    for x in [1e-14, 1e-10, 0.5e-8, 2e-8, 1e-6, 1e-3]:
        g = x / m
        series = m * (1 - x / 2 + x * x / 6 - x ** 3 / 24)
        assert eta(g, K, ty, m) == pytest.approx(K + ty * series, rel=2e-16 * 8)
    # no jump at the series/expm1 switch (m γ̇ = 1e-8): both sides agree with the series to round-off
    for x in [1e-8 * (1 - 1e-12), 1e-8 * (1 + 1e-12)]:
        assert eta(x / m, K, ty, m) == pytest.approx(K + ty * m * (1 - x / 2 + x * x / 6), rel=3e-16)


def test_limit_m_to_infinity_is_bingham():
    K, ty = 0.1, 0.04
    bingham = K + ty / GD
    np.testing.assert_allclose([eta(g, K, ty, INF) for g in GD], bingham, rtol=1e-15)
    err_prev = INF
    for m in [1e2, 1e3, 1e4, 1e6]:
        sel = GD > 1e-2
        err = np.max(np.abs(np.array([eta(g, K, ty, m) for g in GD[sel]]) / bingham[sel] - 1))
        assert err < err_prev or err < 1e-15
        err_prev = err
    assert err_prev < 1e-15
    # stress → τ_y + Kγ̇ for γ̇ ≫ 1/m
    assert R.stress(1.0, K, ty, 1e6, 1.0, 0, 0, INF) == pytest.approx(ty + K, rel=1e-15)


def test_limit_m_to_zero_is_power_law():
    K, ty, n = 0.1, 0.04, 0.6
    for m in [1e-2, 1e-5, 1e-9]:
        diff = np.array([eta(g, K, ty, m, n) for g in GD]) - K * GD ** (n - 1)
        roundoff = 4e-16 * K * GD ** (n - 1)
        assert np.all(diff >= -roundoff) and np.all(diff <= ty * m + roundoff)   # (1-e^{-x})/γ̇ ≤ m
    assert eta(1.0, K, ty, 0.0, n) == K


# -- bi-viscosity ----------------------------------------------------------------------------------------------

def test_biviscosity_plateau_switch_and_yield_branch_n1():
    K, tmax, B = 1e-3, 1e-4, 1000.0
    gc = R.biviscous_switch(K, tmax, B)
    assert gc == pytest.approx(tmax / (B * K))
    for g in [0.0, 1e-9, 0.5 * gc, gc]:
        assert eta(g, K, tmax=tmax, bm=B) == pytest.approx((B + 1) * K, rel=1e-15)     # DualSPHysics plateau
    for g in [gc * (1 + 1e-9), 2 * gc, 1e3 * gc]:
        assert eta(g, K, tmax=tmax, bm=B) == pytest.approx(tmax / g + K, rel=1e-14)
    # continuity of η and τ at the switch
    below, above = eta(gc * (1 - 1e-12), K, tmax=tmax, bm=B), eta(gc * (1 + 1e-12), K, tmax=tmax, bm=B)
    assert abs(below - above) / below < 1e-11
    # tau_yield and m are not used by the bi-viscosity law (DualSPHysics semantics)
    assert eta(3 * gc, K, ty=0.5, m=7.0, tmax=tmax, bm=B) == eta(3 * gc, K, tmax=tmax, bm=B)


@pytest.mark.parametrize("n", [0.5, 1.5])
def test_biviscosity_continuous_for_any_n(n):
    K, tmax, B = 0.02, 0.3, 50.0
    gc = tmax / (B * K)
    plateau = B * K + K * gc ** (n - 1)
    assert eta(0.0, K, n=n, tmax=tmax, bm=B) == pytest.approx(plateau, rel=1e-15)
    below, above = eta(gc * (1 - 1e-12), K, n=n, tmax=tmax, bm=B), eta(gc * (1 + 1e-12), K, n=n, tmax=tmax, bm=B)
    assert abs(below - above) / below < 1e-10
    g = np.geomspace(gc * 1.001, gc * 1e4, 50)
    np.testing.assert_allclose([eta(x, K, n=n, tmax=tmax, bm=B) for x in g], tmax / g + K * g ** (n - 1),
                               rtol=1e-14)
    tau = [R.stress(x, K, 0, 0, n, tmax, B, INF) for x in np.geomspace(gc * 1e-3, gc * 1e3, 200)]
    assert np.all(np.diff(tau) > 0)


def test_yielded_predicate():
    K, ty, m, n = 0.1, 0.04, 10.0, 1.0
    for g in [0.0, 1e-6, 1e-3, 0.01, 0.1, 0.3, 1.0, 10.0]:
        tau = K * g ** n + ty * (1 - math.exp(-m * g))
        assert R.yielded(g, K, ty, m, n, 0, 0, INF) == (tau >= ty)
    assert not R.yielded(0.0, K, ty, m, n, 0, 0, INF)
    assert R.yielded(0.0, K, 0.0, m, n, 0, 0, INF)          # no yield stress: never a plug
    assert R.yielded(1e-9, K, ty, INF, n, 0, 0, INF)        # ideal Bingham flows at any γ̇ > 0
    gc = 1e-4 / (1000 * 1e-3)
    assert not R.yielded(gc, 1e-3, 0, 0, 1, 1e-4, 1000.0, INF)
    assert R.yielded(gc * 1.0001, 1e-3, 0, 0, 1, 1e-4, 1000.0, INF)


# -- cap -------------------------------------------------------------------------------------------------------

def test_default_cap_rules():
    assert R.default_eta_cap(0.1, 0.04, 10.0, 1.0) == pytest.approx(0.1 + 0.4)
    assert R.default_eta_cap(0.1, 0.04, 10.0, 0.5) == pytest.approx(0.5)
    assert R.default_eta_cap(0.1, 0.0, 10.0, 0.5) == 0.1
    assert R.default_eta_cap(0.1, 0.04, 10.0, 1.5) == INF       # thickening: bounded at rest, not capped
    assert R.default_eta_cap(0.1, 0.0, 0.0, 1.0, tau_max=0.1, bi_multi=10) == INF
    assert R.default_eta_cap(0.1, 0.0, INF, 0.5) == INF and R.default_eta_cap(0.1, 0.04, INF, 1.0) == INF
    K, ty, m, n = R.phase_law(Phase(mkfluid=0, rhop=1000, visco=0.1, tau_yield=0.04, hbp_m=10, hbp_n=0.5)).row[:4]
    assert (K, ty, m, n) == (0.1, 0.04, 10.0, 0.5)
    assert R.phase_law(Phase(mkfluid=0, rhop=1000, visco=0.1, hbp_n=0.5)).row[6] == 0.1
    assert R.phase_law(Phase(mkfluid=0, rhop=1000, visco=0.1, hbp_n=0.5), eta_cap=3.0).row[6] == 3.0


def test_cap_removes_divergence_at_rest_for_thinning():
    K, ty, m, n = 0.1, 0.04, 10.0, 0.5
    cap = R.default_eta_cap(K, ty, m, n)
    assert eta(0.0, K, ty, m, n, cap=cap) == cap
    vals = np.array([eta(g, K, ty, m, n, cap=cap) for g in GD])
    raw = naive_hbp(GD, K, ty, m, n)
    assert np.all(vals <= cap)
    np.testing.assert_allclose(vals, np.minimum(raw, cap), rtol=1e-12)
    assert np.any(raw > cap) and np.any(raw < cap)          # the cap acts at low rates only
    # the capped stress stays strictly increasing (invertible)
    tau = vals * GD
    assert np.all(np.diff(tau) > 0)


def test_explicit_cap_on_any_law():
    assert eta(1e3, 0.02, n=1.5, cap=0.1) == 0.1
    assert eta(1e-3, 0.02, n=1.5, cap=0.1) == pytest.approx(0.02 * 1e-3 ** 0.5)


# -- conventions, gradient, arrays ------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1.0, 0.41, 1.5])
def test_dualsphysics_sph_convention_equivalence(n):
    """DualSPHysics' SPH branch (|D| = γ̇/2, η = K|D|^(n−1) + τ_y/(2|D|)(1−e^(−m|D|))) == the standard law
    with K' = 2^(1−n)K and m' = m/2 (validation.md §0)."""
    K, ty, m = 0.1, 0.04, 10.0
    Kp, mp = R.dsph_sph_equivalent(K, m, n)
    for g in GD[::10]:
        D = g / 2
        eta_dsph = K * D ** (n - 1) + ty / (2 * D) * (1 - math.exp(-m * D))
        assert eta(g, Kp, ty, mp, n) == pytest.approx(eta_dsph, rel=1e-12)


def test_shear_rate_from_gradient_invariant():
    s = 3.7
    grad = np.zeros((3, 3))
    grad[0, 2] = s                                 # u(z): simple shear
    assert R.shear_rate_from_gradient(grad) == pytest.approx(s, rel=1e-15)
    assert R.shear_rate_from_gradient(-grad) == pytest.approx(s, rel=1e-15)
    rot = np.array([[0, -1.0, 0], [1.0, 0, 0], [0, 0, 0]])
    assert R.shear_rate_from_gradient(rot) == 0.0  # rigid rotation has no rate of strain
    e = 0.8
    assert R.shear_rate_from_gradient(np.diag([e, -e, 0.0])) == pytest.approx(2 * e, rel=1e-15)
    # frame invariance
    rng = np.random.default_rng(3)
    G = rng.normal(size=(3, 3))
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    assert R.shear_rate_from_gradient(Q @ G @ Q.T) == pytest.approx(R.shear_rate_from_gradient(G), rel=1e-13)
    D = 0.5 * (G + G.T)
    assert R.shear_rate_from_gradient(G) == pytest.approx(math.sqrt(2 * np.sum(D * D)), rel=1e-15)


LAWS = [
    (0.1, 0.0, 0.0, 1.0, 0.0, 0.0, INF),            # Newtonian
    (0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 0.1),            # capped power law
    (0.1, 0.0, 0.0, 1.5, 0.0, 0.0, INF),            # thickening
    (0.1, 0.04, 10.0, 1.0, 0.0, 0.0, 0.5),          # Bingham-Papanastasiou
    (0.1, 0.04, 10.0, 0.5, 0.0, 0.0, 0.5),          # HBP thinning, capped
    (0.1, 0.04, INF, 1.0, 0.0, 0.0, INF),           # ideal Bingham
    (1e-3, 0.0, 0.0, 1.0, 1e-4, 1000.0, INF),       # bi-viscosity
]


@pytest.mark.parametrize("law", LAWS)
def test_array_versions_equal_scalar(law):
    g = np.concatenate([[0.0], np.random.default_rng(0).lognormal(0, 4, 300), -GD[:5]])
    e = R.eta_app_np(g, *law)
    t = R.stress_np(g, *law)
    y = R.yielded_np(g, *law)
    for i, gi in enumerate(g):
        assert e[i] == R.eta_app(gi, *law)
        assert t[i] == R.stress(gi, *law) or (math.isnan(t[i]) and math.isnan(R.stress(gi, *law)))
        assert y[i] == R.yielded(gi, *law)
    assert R.eta_app_np(g.reshape(-1, 2) if g.size % 2 == 0 else g[:-1].reshape(-1, 2), *law).ndim == 2


@numba.njit
def _kernel_like(g, K, ty, m, n, cap):
    s = 0.0
    for i in range(g.shape[0]):
        s += R.eta_app(g[i], K, ty, m, n, 0.0, 0.0, cap)
    return s


def test_callable_from_numba_kernels():
    g = np.geomspace(1e-3, 1e3, 17)
    assert _kernel_like(g, 0.1, 0.04, 10.0, 0.5, 0.5) == pytest.approx(
        sum(R.eta_app(x, 0.1, 0.04, 10.0, 0.5, 0.0, 0.0, 0.5) for x in g), rel=1e-15)


def test_check_law_rejects_bad_parameters():
    R.check_law(0.1, 0.04, 10.0, 0.5)
    for args, msg in [((0.1, -1, 1, 1), ">= 0"), ((0.1, 0, 1, 0), "HBP_n"), ((0.1, 0, 1, 1, 0.1, 0), "Bi_multi"),
                      ((float("nan"), 0, 1, 1), "not a number")]:
        with pytest.raises(NnsphError, match=msg):
            R.check_law(*args, where="phase mkfluid=1")
    with pytest.raises(NnsphError, match="cap"):
        R.check_law(0.1, 0, 1, 1, eta_cap=0.0)


# -- the law registry: a kind plus a parameter row, one dispatch ----------------------------------------------

@pytest.mark.parametrize("law", LAWS)
def test_dispatch_is_the_hbp_function_bit_for_bit(law):
    """PhaseLaw (kind 'hbp' + row) evaluated through the one dispatch law_eta equals eta_app / stress / yielded
    exactly: the registry changes no HBP number."""
    pl = R.hbp_law(*law)
    assert pl.row == tuple(float(x) for x in law)
    g = np.concatenate([[0.0], np.random.default_rng(1).lognormal(0, 4, 300), -GD[:5]])
    assert np.array_equal(pl.eta_np(g), R.eta_app_np(g, *law))
    assert np.array_equal(pl.yielded_np(g), R.yielded_np(g, *law))
    t_ref = R.stress_np(g, *law)
    t = pl.stress_np(g)
    assert np.array_equal(t, t_ref, equal_nan=True)


def test_law_table_layout_and_boundary_column():
    laws = [R.hbp_law(0.1, 0.04, 10.0, 0.5), R.hbp_law(1e-3, tau_max=1e-4, bi_multi=1000.0)]
    tab, names, init = R.law_table(laws)
    assert tab.shape == (R.LAW_ROWS, 3) and names == [] and init.shape == (2, 0)
    assert np.all(tab[R.L_KIND] == R.KIND_HBP) and np.all(tab[R.L_STATE] == -1)
    for k, lw in enumerate(laws):
        assert tuple(tab[R.L_PAR:R.L_PAR + 7, k]) == lw.row
    assert tuple(tab[R.L_PAR:R.L_PAR + 7, 2]) == (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, INF)   # boundary: ν = 0


def test_phase_law_reads_the_dualsphysics_tags_with_the_cap_rule():
    ph = Phase(mkfluid=3, rhop=1000, visco=0.1, tau_yield=0.04, hbp_m=10, hbp_n=0.5)
    lw = R.phase_law(ph)
    assert lw.kind is R.HBP and lw.row == (0.1, 0.04, 10.0, 0.5, 0.0, 0.0, 0.5) and lw.non_newtonian
    assert R.phase_law(ph, eta_cap=2.0)["eta_cap"] == 2.0
    assert not R.phase_law(Phase(mkfluid=0, rhop=1000, visco=0.1)).non_newtonian
    line = lw.describe(1000.0)
    assert "K=0.1 (100 Pa s^n)" in line and "(40 Pa)" in line and "0.5 m^2/s (500 Pa s)" in line


def test_registry_errors_are_one_line_and_named():
    with pytest.raises(NnsphError, match="phase mkfluid=2: unknown law kind 'hpb'.*did you mean 'hbp'"):
        R.PhaseLaw("hpb", {}, "phase mkfluid=2")
    with pytest.raises(NnsphError, match="has no parameter 'tau_yeild'.*did you mean 'tau_yield'"):
        R.PhaseLaw("hbp", {"visco": 0.1, "tau_yeild": 1.0}, "x")
    with pytest.raises(NnsphError, match="needs visco="):
        R.PhaseLaw("hbp", {}, "x")
    with pytest.raises(NnsphError, match="HBP_n must be > 0"):
        R.PhaseLaw("hbp", {"visco": 0.1, "HBP_n": 0.0}, "x")
    assert set(R.state_fields()) <= set(__import__("nnsph.snapshot", fromlist=["FIELDS"]).FIELDS)
