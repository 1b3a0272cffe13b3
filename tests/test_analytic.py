"""Analytic reference solutions (postprocess.analytic): limits, identities, quadrature, and every analytic
reference CSV in tests/data/reference/ (copied from reference/data; docs/references.md §1)."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from nnsph.errors import NnsphError
from nnsph.rheology import dsph_sph_equivalent
from postprocess import analytic as A
from postprocess.analytic import Law
from postprocess.refdata import load_reference_csv, reference_path

REF = Path(__file__).parent / "data" / "reference"


def ref(name):
    return load_reference_csv(REF / name)[1]


def relmax(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# =================================================================================================================
# the law object: inversion and Φ
# =================================================================================================================

LAWS = {
    "newtonian": Law.newtonian(0.1),
    "power-thinning": Law.power_law(0.1, 0.5),
    "power-thickening": Law.power_law(0.1, 1.5),
    "bingham": Law.bingham(0.1, 0.04),
    "hb": Law.herschel_bulkley(0.1, 0.04, 0.5),
    "hbp": Law.hbp(0.1, 0.04, 10.0, 1.0),
    "hbp-thinning-capped": Law.hbp(0.1, 0.04, 10.0, 0.5),          # default cap K + m tau_y acts at low rates
    "hbp-thickening": Law.hbp(0.1, 0.04, 10.0, 1.5),
    "biviscous": Law.biviscous(1e-3, 1e-4, 1000.0),
    "biviscous-thinning": Law.biviscous(0.02, 0.3, 50.0, n=0.5),
    "user-cap-thickening": Law(K=0.1, tau_y=0.04, m=10.0, n=1.5, eta_cap=0.6),   # cap at both ends
}


@pytest.mark.parametrize("name", LAWS)
def test_inverse_and_phi_against_quadrature(name):
    law = LAWS[name]
    tau = np.geomspace(1e-6, 1e3, 60) * max(law.yield_stress, 0.01)
    g = law.shear_rate(tau)
    if not law.ideal:
        np.testing.assert_allclose(law.stress(g), tau, rtol=1e-13)
    else:
        flow = tau > law.tau_y
        np.testing.assert_allclose(law.stress(g[flow]), tau[flow], rtol=1e-13)
        assert np.all(g[~flow] == 0)
    np.testing.assert_array_equal(law.shear_rate(-tau), -g)
    # Φ(γ̇) = γ̇T(γ̇) − ∫₀^γ̇ T, by quadrature independent of the closed forms
    for gi in g[::7]:
        if gi == 0:
            continue
        brk = [b for iv in law._capped_intervals for b in iv if 0 < b < gi]
        if law.tau_max > 0:
            brk.append(law.tau_max / (law.bi_multi * law.K))
        pts = sorted(set([b for b in brk if 0 < b < gi]))
        integral, _ = integrate.quad(lambda x: float(law.stress(x)), 0.0, gi, points=pts or None, epsabs=0,
                                     epsrel=1e-13, limit=400)
        expected = gi * float(law.stress(gi)) - integral
        assert float(law.phi(gi)) == pytest.approx(expected, rel=1e-9, abs=1e-14 * gi * float(law.stress(gi)))


def test_cap_intervals_found():
    assert LAWS["hbp"]._capped_intervals == []                            # n = 1: cap = η(0), never acts
    (a, b), = LAWS["hbp-thinning-capped"]._capped_intervals
    assert a == 0.0 and float(LAWS["hbp-thinning-capped"].eta(b * 1.0001)) < LAWS["hbp-thinning-capped"].eta_cap
    ivs = LAWS["user-cap-thickening"]._capped_intervals
    assert len(ivs) == 1 and ivs[0][1] == math.inf          # K γ̇^0.5 exceeds 0.6 at high rates


def test_law_validation():
    with pytest.raises(NnsphError, match="K must be > 0"):
        Law(K=0.0, tau_y=1.0)
    with pytest.raises(NnsphError, match="ideal"):
        Law(K=1.0, tau_y=1.0, eta_cap=3.0)
    with pytest.raises(NnsphError, match="Bi_multi"):
        Law(K=1.0, tau_max=1.0)


# =================================================================================================================
# Newtonian start-up series (Morris, Fox & Zhu 1997)
# =================================================================================================================

def test_morris_series_tends_to_steady_and_starts_from_rest():
    L, F, nu = 1e-3, 2e-4, 1e-6
    y = np.linspace(0, L, 41)
    steady = A.morris_poiseuille_steady(y, L, F, nu)
    assert np.max(steady) == pytest.approx(F * L * L / (8 * nu))
    np.testing.assert_allclose(A.morris_poiseuille(y, 50 * L * L / nu, L, F, nu), steady, atol=1e-16)
    assert np.all(A.morris_poiseuille(y, 0.0, L, F, nu) == 0)
    # early times: the core accelerates freely, u = F t
    t = 1e-4 * L * L / nu
    assert float(A.morris_poiseuille(L / 2, t, L, F, nu)) == pytest.approx(F * t, rel=1e-12)
    # Couette: linear at late times, rest at t = 0, plates held
    U = 2.5e-5
    np.testing.assert_allclose(A.morris_couette(y, 50 * L * L / nu, L, U, nu), U * y / L, atol=1e-18)
    u = A.morris_couette(y, 0.3, L, U, nu)
    assert abs(u[0]) < 1e-20 and u[-1] == pytest.approx(U, rel=1e-12)
    # a moving bottom wall by superposition: both walls at U is symmetric and tends to the uniform flow U
    both = A.morris_couette(y, 0.03, L, U, nu, u_bottom=U)
    np.testing.assert_allclose(both, both[::-1], rtol=1e-12)
    assert both[0] == pytest.approx(U, rel=1e-12) and 0 < both[20] < U
    np.testing.assert_allclose(A.morris_couette(y, 50 * L * L / nu, L, U, nu, u_bottom=U), U, rtol=1e-12)


@pytest.mark.parametrize("t", [0.01, 0.1, 0.5])
def test_morris_series_solves_the_diffusion_equation(t):
    """u_t = ν u_yy + F by finite differences of the series itself (independent of the data files)."""
    L, F, nu = 1e-3, 2e-4, 1e-6
    y = np.linspace(0.1 * L, 0.9 * L, 9)
    dt, dy = 1e-4 * t, 1e-3 * L
    ut = (A.morris_poiseuille(y, t + dt, L, F, nu) - A.morris_poiseuille(y, t - dt, L, F, nu)) / (2 * dt)
    uyy = (A.morris_poiseuille(y + dy, t, L, F, nu) - 2 * A.morris_poiseuille(y, t, L, F, nu)
           + A.morris_poiseuille(y - dy, t, L, F, nu)) / dy ** 2
    np.testing.assert_allclose(ut, nu * uyy + F, rtol=1e-5, atol=1e-6 * F)


def test_morris_reference_csvs():
    d = ref("morris_poiseuille_transient.csv")
    for k in d:
        if k.startswith("u_t"):
            assert relmax(A.morris_poiseuille(d["y"], float(k[3:]), 1e-3, 2e-4, 1e-6), d[k]) < 1e-11
    assert relmax(A.morris_poiseuille_steady(d["y"], 1e-3, 2e-4, 1e-6), d["u_steady"]) < 1e-12
    d = ref("morris_poiseuille_centreline.csv")
    np.testing.assert_allclose(A.morris_poiseuille_centre(d["t"], 1e-3, 2e-4, 1e-6), d["u_centre"],
                               rtol=1e-10, atol=1e-15)
    d = ref("morris_couette_transient.csv")
    for k in d:
        if k.startswith("u_t"):
            assert relmax(A.morris_couette(d["y"], float(k[3:]), 1e-3, 2.5e-5, 1e-6), d[k]) < 1e-11
    assert relmax(A.couette_steady(d["y"], 1e-3, 2.5e-5), d["u_steady"]) < 1e-14


def test_couette_powerlaw_mol_data():
    """The MOL start-ups (N = 100 cells): n = 1 against the Morris series (the MOL's own error is ~1.5e-4);
    at t = 1 s every n is within the start-up distance of the steady linear profile u = Uy/L."""
    d = ref("couette_powerlaw_startup_mol.csv")
    U, L, nu = 2.5e-5, 1e-3, 1e-6
    errs = [relmax(A.morris_couette(d["y"], float(k.split("_t")[1]), L, U, nu), d[k])
            for k in d if k.startswith("u_n1_")]
    assert max(errs) < 3e-4
    assert errs == sorted(errs, reverse=True)                 # converges towards the series in time
    assert relmax(d["u_n1_t1"], A.couette_steady(d["y"], L, U)) < 1e-3
    for n in ("0.5", "1.5"):
        assert relmax(d[f"u_n{n}_t1"], A.couette_steady(d["y"], L, U)) < 0.02


# =================================================================================================================
# steady plane Poiseuille
# =================================================================================================================

@pytest.mark.parametrize("n", [0.5, 1.0, 1.5])
@pytest.mark.parametrize("tau_y", [0.0, 0.02])
def test_ideal_poiseuille_closed_form_and_flow_rate(n, tau_y):
    a, G, K = 5e-4, 1000.0, 0.1
    y = np.linspace(-a, a, 201)
    law = Law.herschel_bulkley(K, tau_y, n)
    cf = A.hb_poiseuille_ideal(y, a, G, K, tau_y, n)
    np.testing.assert_allclose(A.poiseuille_steady(y, a, G, law), cf, rtol=1e-12, atol=1e-15 * cf.max())
    Q = A.hb_poiseuille_flow_rate(a, G, K, tau_y, n)
    quad, _ = integrate.quad(lambda s: float(A.hb_poiseuille_ideal(s, a, G, K, tau_y, n)), -a, a,
                             points=[-tau_y / G, tau_y / G], epsrel=1e-13)
    assert Q == pytest.approx(quad, rel=1e-10)
    assert A.poiseuille_flow_rate(a, G, law) == pytest.approx(Q, rel=1e-9)
    # sign of the driving force
    np.testing.assert_allclose(A.poiseuille_steady(y, a, -G, law), -A.poiseuille_steady(y, a, G, law))
    assert A.hb_poiseuille_flow_rate(a, -G, K, tau_y, n) == -Q


def test_hbp_tends_to_bingham_and_centre_identity():
    a, G, K, ty = 5e-4, 1000.0, 1e-3, 0.1
    y = np.linspace(-a, a, 101)
    bingham = A.hb_poiseuille_ideal(y, a, G, K, ty, 1.0)
    prev = math.inf
    for m in [10.0, 100.0, 1e3, 1e4]:
        hbp = A.poiseuille_steady(y, a, G, Law.hbp(K, ty, m))
        err = relmax(hbp, bingham)
        assert err < prev
        prev = err
        # docs/references.md §1(c): u_centre(HBP) = u_plug(Bingham) + τ_y/(ρ g m), exactly
        uc = float(A.poiseuille_steady(0.0, a, G, Law.hbp(K, ty, m)))
        assert uc == pytest.approx(bingham.max() + ty / (G * m), rel=1e-13)
    assert prev < 2e-5


@pytest.mark.parametrize("n", [0.5, 1.0, 1.5])
def test_yield_stress_to_zero_gives_power_law(n):
    a, G, K = 5e-4, 1000.0, 0.1
    y = np.linspace(-a, a, 51)
    pl = A.hb_poiseuille_ideal(y, a, G, K, 0.0, n)
    for ty in [1e-4, 1e-7]:
        law = Law.hbp(K, ty, 10.0, n, eta_cap=math.inf)
        assert relmax(A.poiseuille_steady(y, a, G, law), pl) < 50 * ty / (G * a)
    np.testing.assert_allclose(A.poiseuille_steady(y, a, G, Law.hbp(K, 0.0, 10.0, 1.0)),
                               A.morris_poiseuille_steady(y + a, 2 * a, G, K), rtol=1e-12, atol=1e-18)


def test_lapillonne_reference_csv():
    """Lapillonne et al. (2025) Poiseuille A/B: every analytic column (standard and DualSPHysics convention,
    bi-viscosity, Newtonian; velocity, shear rate and apparent viscosity)."""
    d = ref("lapillonne_poiseuille_steady_particles.csv")
    y, a, G, K, ty = d["y"], 5e-4, 1000.0, 1e-3, 0.1
    assert relmax(A.poiseuille_steady(y, a, G, Law.bingham(K, ty)), d["u_bingham"]) < 1e-12
    assert relmax(A.hb_poiseuille_ideal(y, a, G, K, ty), d["u_bingham"]) < 1e-12
    assert relmax(A.poiseuille_steady(y, a, G, Law.newtonian(K)), d["u_newtonian_K"]) < 1e-12
    assert relmax(A.poiseuille_steady(y, a, G, Law.biviscous(K, ty, 1000.0)), d["u_biviscous_B1000"]) < 1e-10
    for m in (10, 100):
        for suffix, (Km, mm) in (("", (K, m)), ("_dsph50", dsph_sph_equivalent(K, m, 1.0))):
            law = Law.hbp(Km, ty, mm)
            assert relmax(A.poiseuille_steady(y, a, G, law), d[f"u_hbp_m{m}{suffix}"]) < 1e-10
            gd = law.shear_rate(G * np.abs(y))
            assert relmax(gd, d[f"gd_hbp_m{m}{suffix}"]) < 1e-12
            assert relmax(law.eta(gd), d[f"eta_hbp_m{m}{suffix}"]) < 1e-10


def test_lapillonne_centreline_history_reaches_exact_steady_state():
    """The MOL start-ups (N = 400) end within their discretisation error (~1e-5) of the exact steady centre
    velocity (mean of the two central cells); the Newtonian column follows the Morris series throughout."""
    d = load_reference_csv(reference_path("lapillonne_poiseuille_centreline_history.csv"))[1]
    a, G, K, ty = 5e-4, 1000.0, 1e-3, 0.1
    yc = np.array([-a / 400, a / 400])
    for col, law in [("uc_newtonian_K", Law.newtonian(K)), ("uc_bingham_m1e4", Law.hbp(K, ty, 1e4)),
                     ("uc_hbp_m10", Law.hbp(K, ty, 10)), ("uc_hbp_m100", Law.hbp(K, ty, 100)),
                     ("uc_hbp_m10_dsph50", Law.hbp(K, ty, 5)), ("uc_hbp_m100_dsph50", Law.hbp(K, ty, 50))]:
        steady = A.poiseuille_steady(yc, a, G, law).mean()
        assert d[col][-1] == pytest.approx(steady, rel=2e-5), col
    series = np.array([A.morris_poiseuille(yc + a, t, 2 * a, G / 1000.0, K / 1000.0).mean() for t in d["t"]])
    assert relmax(series, d["uc_newtonian_K"]) < 2e-5
    # initial core acceleration g − τ_y/(ρ a) (docs/references.md §1(c)) is below g for the yield-stress fluids
    assert d["uc_hbp_m100"][1] / d["t"][1] < 1.0


# =================================================================================================================
# incline
# =================================================================================================================

@pytest.mark.parametrize("n", [0.5, 1.0, 1.5])
def test_incline_ideal_and_regularised(n):
    h, Gs, K, ty = 0.01, 500.0, 0.5, 1.5
    z = np.linspace(0, h, 201)
    ideal = A.incline_ideal(z, h, Gs, K, ty, n)
    np.testing.assert_allclose(A.incline_steady(z, h, Gs, Law.herschel_bulkley(K, ty, n)), ideal,
                               rtol=1e-12, atol=1e-15 * ideal.max())
    # plug at the top: u constant over the top h_p = τ_y/G_s
    hp = ty / Gs
    assert np.ptp(ideal[z >= h - hp]) < 1e-15 * ideal.max()
    # mean velocity formula vs quadrature
    Um = A.incline_mean_velocity_ideal(h, Gs, K, ty, n)
    assert Um * h == pytest.approx(A.incline_flow_rate(h, Gs, Law.herschel_bulkley(K, ty, n)), rel=1e-9)
    # regularised → ideal as m → ∞; Newtonian limit: u = G z(2h − z)/(2μ)
    assert relmax(A.incline_steady(z, h, Gs, Law.hbp(K, ty, 1e5, n, eta_cap=math.inf)), ideal) < 1e-4
    np.testing.assert_allclose(A.incline_steady(z, h, Gs, Law.newtonian(K)), Gs * z * (2 * h - z) / (2 * K),
                               rtol=1e-12, atol=1e-18)


# =================================================================================================================
# layered channels
# =================================================================================================================

def test_two_layer_reference_csv():
    d = ref("two_layer_poiseuille_A_bodyforce_rho1200_1000_mu10.csv")
    y = d["y"]
    args = dict(H=1e-3, h1=5e-4, mu1=1e-2, mu2=1e-3, f1=1200.0, f2=1000.0)
    assert relmax(A.two_layer_newtonian(y, **args), d["u"]) < 1e-12
    u, tau = A.layered_channel_steady(y, [0, 5e-4, 1e-3], [Law.newtonian(1e-2), Law.newtonian(1e-3)],
                                      [1200.0, 1000.0], return_stress=True)
    assert relmax(u, d["u"]) < 1e-12
    assert relmax(tau, d["tau_xy"]) < 1e-12


@pytest.mark.parametrize("U", [0.0, 0.3, -0.2])
def test_layers_solver_equals_two_layer_closed_form_with_moving_wall(U):
    y = np.linspace(0, 1e-3, 301)
    cf = A.two_layer_newtonian(y, 1e-3, 3e-4, 1e-2, 1e-3, 1200.0, 1000.0, U=U)
    num = A.layered_channel_steady(y, [0, 3e-4, 1e-3], [Law.newtonian(1e-2), Law.newtonian(1e-3)],
                                   [1200.0, 1000.0], u_top=U)
    np.testing.assert_allclose(num, cf, rtol=1e-11, atol=1e-13 * np.max(np.abs(cf)))


@pytest.mark.parametrize("name", ["hbp", "hbp-thinning-capped", "bingham", "hbp-thickening", "biviscous"])
def test_one_layer_and_split_layers_equal_single_law(name):
    law = LAWS[name]
    a, G = 0.02, 20.0 if name != "biviscous" else 0.02
    y = np.linspace(-a, a, 161)
    single = A.poiseuille_steady(y, a, G, law)
    one = A.layered_channel_steady(y, [-a, a], [law], [G])
    np.testing.assert_allclose(one, single, rtol=1e-10, atol=1e-12 * single.max())
    three = A.layered_channel_steady(y, [-a, -0.3 * a, 0.1 * a, a], [law] * 3, [G] * 3)
    np.testing.assert_allclose(three, single, rtol=1e-10, atol=1e-12 * single.max())


@pytest.mark.parametrize("name", ["power-thinning", "hbp-thinning-capped", "hbp-thickening"])
def test_layers_couette_is_linear_for_any_law(name):
    y = np.linspace(0, 1e-2, 51)
    u = A.layered_channel_steady(y, [0, 1e-2], [LAWS[name]], [0.0], u_top=0.05)
    np.testing.assert_allclose(u, 0.05 * y / 1e-2, rtol=1e-12, atol=1e-16)
    # two different laws: piecewise linear, same stress
    u2, tau = A.layered_channel_steady(y, [0, 4e-3, 1e-2], [LAWS[name], Law.newtonian(0.3)], [0.0, 0.0],
                                       u_top=0.05, return_stress=True)
    assert np.ptp(tau) < 1e-12 * abs(tau[0])
    g_low = (u2[1] - u2[0]) / (y[1] - y[0])
    assert float(LAWS[name].stress(g_low)) == pytest.approx(tau[0], rel=1e-9)


def test_dsph_poiseuille_nn_two_phase_reference_csv():
    """CasePoiseuilleNN steady state: Newtonian lower half, Bingham-like upper half (docs/references.md §1(e))."""
    d = ref("dsph_poiseuille_nn_two_phase_steady.csv")
    z, f = d["z"], [100.0, 100.0]          # rho g_x = 1000 * 0.1
    lower = Law.newtonian(100.0)
    Kp, mp = dsph_sph_equivalent(100.0, 10.0, 1.0)
    for col, upper in [("bingham", Law.bingham(100.0, 40.0)), ("hbp_m10", Law.hbp(100.0, 40.0, 10.0)),
                       ("hbp_m10_dsph50", Law.hbp(Kp, 40.0, mp)), ("newtonian_both", Law.newtonian(100.0))]:
        u, tau = A.layered_channel_steady(z, [0.0, 0.5, 1.0], [lower, upper], f, return_stress=True)
        assert relmax(u, d[f"u_{col}"]) < 1e-10, col
        assert relmax(tau, d[f"tau_{col}"]) < 1e-10, col
    # the published maxima (docs/references.md §1(e))
    assert d["u_bingham"].max() == pytest.approx(0.0529, abs=1e-4)
    assert d["u_hbp_m10"].max() == pytest.approx(0.0691, abs=1e-4)
    assert d["u_hbp_m10_dsph50"].max() == pytest.approx(0.0802, abs=1e-4)


def test_layers_input_errors():
    with pytest.raises(NnsphError, match="need 2 laws"):
        A.layered_channel_steady([0.1], [0, 0.5, 1], [Law.newtonian(1)], [1, 1])
    with pytest.raises(NnsphError, match="increase"):
        A.layered_channel_steady([0.1], [0, 1, 0.5], [Law.newtonian(1)] * 2, [1, 1])
