"""The Cross law (nnsph.rheology kind 'cross'), the first law added through the registry: its limits, continuity
and monotone stress, the closed-form inverse of m = 1, the <law> XML extension with located errors, and a coarse
plane Poiseuille run against the exact steady profile (γ̇(τ) in closed form at τ = g·y, u by quadrature)."""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from nnsph import rheology as R
from nnsph.case import Phase, load_case
from nnsph.errors import CaseError, NnsphError

E0, EI, LAM = 2e-5, 2e-6, 0.1          # the test case's kinematic η0, η∞ [m²/s] and λ [s]
G, A = 1.0, 5e-4                        # body force [m/s²] and channel half-width [m]
DATA = Path(__file__).parent / "data" / "law"


def cross(m=1.0, e0=E0, ei=EI, lam=LAM):
    return R.PhaseLaw("cross", {"eta0": e0, "eta_inf": ei, "lambda": lam, "m": m}, "test")


@pytest.mark.parametrize("m", [0.5, 1.0, 2.0])
def test_limits_continuity_and_formula(m):
    lw = cross(m, ei=EI if m <= 1 else 0.2 * E0)       # m = 2 needs η∞ ≥ (η0 − η∞)/8 for a monotone stress
    e0, ei = lw["eta0"], lw["eta_inf"]
    g = np.geomspace(1e-8, 1e8, 801)
    eta = lw.eta_np(g)
    assert lw.eta_np(np.array([0.0]))[0] == pytest.approx(e0, rel=2e-16)          # η(0) = η0 (to 1 ulp)
    lo, hi = lw.eta_np(np.array([1e-40, 1e40]))
    assert lo == pytest.approx(e0, rel=1e-12) and hi == pytest.approx(ei, rel=1e-12)     # the two plateaus
    np.testing.assert_allclose(eta, ei + (e0 - ei) / (1 + (LAM * g) ** m), rtol=1e-14)
    assert np.all(np.diff(eta) <= 0)                                              # shear thinning
    # continuity: neighbouring rates 1e-9 apart give viscosities 1e-9 apart (relative)
    assert np.max(np.abs(lw.eta_np(g * (1 + 1e-9)) / eta - 1)) < 1e-8
    tau = lw.stress_np(g)
    assert np.all(np.diff(tau) > 0)                                               # monotone stress
    assert np.array_equal(lw.stress_np(-g), -tau) and lw.stress_np(np.array([0.0]))[0] == 0.0
    assert np.all(lw.yielded_np(g))                                               # no yield stress


def test_closed_form_inverse_of_m1():
    """τ(γ̇(τ)) = τ over twelve decades: γ̇ = [(τλ − η0) + √((η0 − τλ)² + 4η∞λτ)]/(2η∞λ)."""
    lw = cross()
    tau = np.geomspace(1e-12, 1.0, 500)
    gd = R.CrossKind.shear_rate_m1(tau, E0, EI, LAM)
    np.testing.assert_allclose(lw.stress_np(gd), tau, rtol=1e-12)
    assert R.CrossKind.shear_rate_m1(0.0, E0, EI, LAM) == 0.0


def test_domain_checks():
    with pytest.raises(NnsphError, match="eta0 > 0"):
        cross(e0=0.0)
    with pytest.raises(NnsphError, match="shear thinning"):
        cross(ei=2 * E0)
    with pytest.raises(NnsphError, match="stress increasing"):
        cross(m=3.0)                                     # η∞ = η0/10 < (η0 − η∞)(m−1)²/(4m)
    with pytest.raises(NnsphError, match="needs lambda="):
        R.PhaseLaw("cross", {"eta0": 1.0}, "test")
    line = cross().describe(1000.0)
    assert "eta0=2e-05 m^2/s (0.02 Pa s)" in line and "lambda=0.1 s" in line


def _def_xml(tmp_path, law):
    src = (DATA / "CaseCrossPoiseuille_Def.xml").read_text()
    src = src.replace('<law kind="cross" eta0="2e-5" eta_inf="2e-6" lambda="0.1" m="1"', law)
    p = tmp_path / "C_Def.xml"
    p.write_text(src)
    return p


def test_xml_extension_round_trip_and_located_errors(tmp_path):
    from gencase.casedef import generate, write_outputs
    gen = generate(DATA / "CaseCrossPoiseuille_Def.xml")
    ph = gen.case.phases[0]
    assert ph.law == {"kind": "cross", "eta0": E0, "eta_inf": EI, "lambda": LAM, "m": 1.0}
    assert ph.visco == E0                               # the phase's visco: the law at rest
    write_outputs(gen, tmp_path / "out" / "C")
    back = load_case(tmp_path / "out" / "C.xml")
    assert R.phase_law(back.phases[0]) == cross()
    line = next(i + 1 for i, t in enumerate((DATA / "CaseCrossPoiseuille_Def.xml").read_text().splitlines())
                if "<law " in t)
    for law, msg in [('<law kind="cross" eta0="2e-5" eta_inf="2e-6" lamda="0.1" m="1"', "lamda"),
                     ('<law kind="cross" eta0="2e-5" eta_inf="2e-6" m="1"', "needs lambda="),
                     ('<law kind="crosss" eta0="2e-5" eta_inf="2e-6" lambda="0.1" m="1"', "did you mean 'cross'"),
                     ('<law kind="cross" eta0="2e-5" eta_inf="3e-5" lambda="0.1" m="1"', "shear thinning")]:
        with pytest.raises(CaseError, match=msg) as ei:
            generate(_def_xml(tmp_path, law))
        assert f":{line}" in str(ei.value) and "law" in str(ei.value)
    with pytest.raises(CaseError, match="<visco> and <law> both given"):
        generate(_def_xml(tmp_path, '<visco value="1e-5"/><law kind="cross" eta0="2e-5" eta_inf="2e-6" '
                                    'lambda="0.1" m="1"'))


def exact_profile(z):
    """Steady u(z) between the plates z = ±A: u = ∫_|z|^A γ̇(G s) ds, γ̇ the closed form of m = 1."""
    gd = lambda s: float(R.CrossKind.shear_rate_m1(G * s, E0, EI, LAM))  # noqa: E731
    return np.array([integrate.quad(gd, abs(zz), A, epsabs=0, epsrel=1e-12)[0] for zz in np.atleast_1d(z)])


def profile_error(tmp_path, dp):
    """Relative L2 error of the dp-binned steady profile of a run of the test case at spacing dp."""
    from gencase.casedef import generate, write_outputs
    from nnsph.snapshot import TYPE_FLUID, read_snapshot
    from solver.run import RunRequest, run
    gen = generate(DATA / "CaseCrossPoiseuille_Def.xml", dp=dp)
    base = tmp_path / f"dp{dp:g}" / "C"
    write_outputs(gen, base)
    out = run(RunRequest(str(base), str(tmp_path / f"run{dp:g}"), quiet=True))
    snap = read_snapshot(sorted((out / "data").glob("Part_*.npz"))[-1])
    fl = snap["type"] == TYPE_FLUID
    z, u = snap["pos"][fl, 2], snap["vel"][fl, 0]
    keys = np.round(z / dp - 0.5).astype(int)
    zb = np.array([z[keys == k].mean() for k in np.unique(keys)])
    ub = np.array([u[keys == k].mean() for k in np.unique(keys)])
    ref = exact_profile(zb)
    return float(np.linalg.norm(ub - ref) / np.linalg.norm(ref)), snap


def test_prepass_evaluates_the_cross_law_per_particle():
    """The solver's rheology pre-pass evaluates the Cross kind through the dispatch: η_i = law(γ̇_i) for every real
    particle of a periodic shear layer (float32 storage), and the log line names the law with dynamic units."""
    from solver.config import resolve_options
    from solver.simulation import Simulation
    from solver_helpers import build, lattice, make_case
    dp, n = 0.02, 16
    ph = Phase(mkfluid=0, rhop=1000.0, visco=1e-2, csound=10.0, gamma=7.0,
               law={"kind": "cross", "eta0": 1e-2, "eta_inf": 1e-3, "lambda": 2.0, "m": 1.0})
    p = {"RheologyTreatment": 2, "ViscoTreatment": 2, "Visco": 0.0, "XPeriodicIncZ": 0.0, "VelocityGradientType": 2}
    case = make_case(name="Shear", dp=dp, cs0=10.0, gravity=(0, 0, 0), parameters=p, phases=[ph],
                     domain=((0.0, 0.0, -1.0), (n * dp, 0.0, 2.0)))
    pos = lattice((0.5 * dp, 0, 0.5 * dp), ((n - 0.5) * dp, 0, (n - 0.5) * dp), dp)
    vel = np.zeros_like(pos)
    vel[:, 0] = 0.5 * pos[:, 2] ** 2 / dp          # a shear rate varying across the layer
    case, snap = build(case, [{"kind": "fluid", "pos": pos, "vel": vel}])
    sim = Simulation(case, resolve_options(case), snap)
    sim.sort()
    sim.update_viscosity()
    m = sim.p.m
    real = sim.p.img[:m] == 0
    gd = sim.gdot[:m][real]
    assert gd.max() > 5 * gd.min() > 0
    lw = R.phase_law(ph)
    np.testing.assert_array_equal(sim.p.eta[:m][real], lw.eta_np(gd).astype(np.float32))
    assert any("non-Newtonian (cross), eta0=0.01 m^2/s (10 Pa s)" in line for line in sim.law_lines())


@pytest.mark.slow
def test_cross_poiseuille_coarse(tmp_path):
    """2a/dp = 20 (the case's own dp: three wall layers) to t = 0.32 s, about five momentum-diffusion times
    a²/η of the thinned near-wall fluid: the SPH profile within 4 % (rel. L2) of the exact one, and the
    per-particle η of the snapshot is the law at the particle's own shear rate. (At t = 0.08 s the profile is
    still developing: 14.8 % measured; 2a/dp = 10 via --dp leaves a single wall layer and is not used.)"""
    err, snap = profile_error(tmp_path, 5e-5)
    assert err < 0.04, err
    fl = snap["type"] == 3
    np.testing.assert_allclose(snap["eta"][fl], cross().eta_np(snap["shear_rate"][fl]), rtol=1e-6)
