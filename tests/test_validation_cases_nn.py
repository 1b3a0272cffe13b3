"""The single-phase / two-layer validation targets: the error sources found in CaseHBPoiseuille05/15,
CasePowerLawPoiseuille and CaseTwoLayerPoiseuille (docs/cases.md, "Measured errors and their causes").

- The no-slip drag of a DBC wall on a phase whose density ρ_k differs from the reference ρ0 of the boundary
  particles must not depend on ρ0 (the wall side of the Morris pair carries the fluid's *dynamic* viscosity
  μ_i = ρ_iη_i; with the kinematic η_j = η_i the bottom wall of CaseTwoLayerPoiseuille, ρ 1200 against ρ0 1000,
  dragged 9 % too little: the lower layer slid by 0.18 dp instead of 0.07 dp).
- The FDA pair shear rate γ̇_ij = sqrt(|v_ij|²/r² + (v_ij·x_ij)²/r⁴) is |du/dz|·|cos θ|·sqrt(1 + sin²θ) in
  simple shear (θ: pair angle from the shear normal), so the law evaluated per pair is not the prescribed law
  for n ≠ 1 or with a yield stress: on the h = √2·dp Wendland lattice the effective consistency is 1.035 K
  (n = 0.5), 0.969 K (n = 1.5) and the effective yield stress 1.074 τ_y, at every resolution
  (:func:`fda_lattice_factors`). The SPH-gradient pre-pass evaluates the law at the particle's own γ̇.
"""

import math

import numpy as np
import pytest

from nnsph import kernels
from nnsph.case import Phase
from solver.config import resolve_options
from solver.simulation import Simulation
from solver_helpers import build, lattice, make_case


def _phase(rhop, **law):
    kw = dict(visco=1e-2, tau_yield=0.0, hbp_m=0.0, hbp_n=1.0, csound=10.0, gamma=7.0)
    kw.update(law)
    return Phase(mkfluid=0, rhop=rhop, **kw)


def _wall_shear(rhop0, rhop, vgt, law, dp=0.02, n=16, rate=0.5):
    """A fluid layer of phase density ``rhop`` on a DBC wall (3 rows, first row at z = 0, at rest; boundary
    particles at the reference density ``rhop0``), periodic in x, in the shear u = rate·z; no gravity, so at the
    initial densities every pressure is 0 and the accelerations are viscous only."""
    p = {"RheologyTreatment": 2, "ViscoTreatment": 2, "Visco": 0.0, "RelaxationDt": 1.0, "XPeriodicIncZ": 0.0,
         "VelocityGradientType": vgt, "DensityDT": 0, "RhopOutMin": 100.0, "RhopOutMax": 5000.0}
    case = make_case(name="WallShear", dp=dp, cs0=10.0, gravity=(0, 0, 0), rhop0=rhop0, parameters=p,
                     phases=[_phase(rhop, **law)], domain=((0.0, 0.0, -1.0), (n * dp, 0.0, 2.0)))
    wall = lattice((0.5 * dp, 0, -2 * dp), ((n - 0.5) * dp, 0, 0.0), dp)
    fluid = lattice((0.5 * dp, 0, dp), ((n - 0.5) * dp, 0, n * dp), dp)
    vel = np.zeros_like(fluid)
    vel[:, 0] = rate * fluid[:, 2]
    case, snap = build(case, [{"kind": "fixed", "pos": wall}, {"kind": "fluid", "pos": fluid, "vel": vel}])
    sim = Simulation(case, resolve_options(case), snap)
    sim.evaluate()
    out = sim.field_by_idp("ace").astype(np.float64)
    fl = snap["type"] == 3
    return snap["pos"][fl, 2], out[fl]


@pytest.mark.parametrize("vgt, law", [(2, {}), (1, {}), (2, dict(tau_yield=1e-3, hbp_m=20.0, hbp_n=0.5)),
                                      (1, dict(tau_yield=1e-3, hbp_m=20.0, hbp_n=0.5))])
def test_wall_drag_does_not_depend_on_the_boundary_reference_density(vgt, law):
    """The same phase (ρ = 1200) against walls whose particles carry ρ0 = 1000 or ρ0 = 1200: identical
    accelerations (before the fix the rows within 2h of the wall differed by ≈ 9 %)."""
    z, a = _wall_shear(1000.0, 1200.0, vgt, law)
    _, b = _wall_shear(1200.0, 1200.0, vgt, law)
    near = z < 3.5 * 0.02
    assert np.abs(b[near, 0]).max() > 0.0                      # the wall rows do feel a drag
    scale = np.abs(b[:, 0]).max()
    assert np.allclose(a[:, 0], b[:, 0], rtol=1e-9, atol=1e-9 * scale)


def fda_lattice_factors(n: float, h_over_dp: float = math.sqrt(2.0)) -> tuple[float, float]:
    """(K_eff/K, τ_y,eff/τ_y) of the FDA pair law in the simple shear u = γ̇z on the 2D lattice: the stress
    carried across a plane by the Morris pairs is Σ_j F_j z_j² η(γ̇ f_j) γ̇ with f_j = γ̇_ij/γ̇, against
    Σ_j F_j z_j² η(γ̇) γ̇ for the exact law; the power term scales with f^(n−1), the yield term with 1/f."""
    dp, h = 1.0, h_over_dp
    k = np.arange(-6, 7)
    X, Z = (c.ravel() for c in np.meshgrid(k * dp, k * dp))
    r = np.hypot(X, Z)
    sel = (r > 0) & (r < 2 * h) & (Z != 0)
    X, Z, r = X[sel], Z[sel], r[sel]
    w = kernels.f_numpy(kernels.WENDLAND, 2, h, r) * Z ** 2
    f = np.abs(Z) / r * np.sqrt(1.0 + (X / r) ** 2)
    return float(np.sum(w * f ** (n - 1.0)) / np.sum(w)), float(np.sum(w / f) / np.sum(w))


def test_fda_pair_law_factors_match_the_solver():
    """The lattice factors of :func:`fda_lattice_factors` are those of the solver's FDA Morris pass: the wall-free
    power-law shear u = A z² (γ̇ = 2A|z|, ∂τ/∂z = K n (2A)^n z^(n−1)·sign) gives K_eff/K from the FDA run and ≈ 1
    from the SPH-gradient run (the law at the particle's own γ̇)."""
    from solver_helpers import periodic_box
    nn, A, K = 1.5, 3.0, 1e-2
    factor, _ = fda_lattice_factors(nn)
    assert factor == pytest.approx(0.9688, abs=1e-3)
    got = {}
    for vgt in (1, 2):
        params = {"ViscoTreatment": 2, "Visco": 0.0, "DensityDT": 0, "RheologyTreatment": 2,
                  "VelocityGradientType": vgt}
        case, snap = periodic_box(n=24, axes="X", params=params,
                                  phases=[Phase(mkfluid=0, rhop=1000.0, visco=K, tau_yield=0.0, hbp_m=0.0,
                                                hbp_n=nn, csound=10.0, gamma=7.0)])
        zc = 0.5 * (snap["pos"][:, 2].min() + snap["pos"][:, 2].max())
        snap.arrays["vel"][:, 0] = A * (snap["pos"][:, 2] - zc) ** 2
        sim = Simulation(case, resolve_options(case), snap)
        sim.evaluate()
        ace = sim.field_by_idp("ace")[:, 0].astype(np.float64)
        z = snap["pos"][:, 2] - zc
        inner = (np.abs(z) > 3 * sim.h) & (np.abs(z) < z.max() - 3 * sim.h)
        exact = K * nn * (2 * A) ** nn * np.abs(z[inner]) ** (nn - 1.0)     # d/dz [K (2A|z|)^n sign z]
        got[vgt] = float(np.median(ace[inner] / exact))
    assert got[1] == pytest.approx(factor, abs=0.01)
    assert got[2] == pytest.approx(1.0, abs=0.01)


def _case_residual(tmp_path, name: str):
    """One force evaluation of case ``name`` (generated by the gencase CLI) with every fluid particle on the exact
    steady profile of its law (postprocess.analytic, cap included): per fluid row (distance from the lower wall
    in dp, (a_visc + g)/g), 0 where the exact profile is a steady state of the case's discrete operator."""
    from click.testing import CliRunner

    from gencase.cli import main
    from gencase_cases import CASES
    from nnsph.case import load_case
    from nnsph.snapshot import read_snapshot
    from postprocess import analytic as A

    out = tmp_path / name / name
    r = CliRunner().invoke(main, [str(CASES / name / f"{name}_Def.xml"), str(out), "--quiet"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    case, snap = load_case(out.with_suffix(".xml")), read_snapshot(out.with_suffix(".npz"))
    dp, g = case.constants.dp, case.constants.gravity[0]
    law = A.Law.from_phase(case.phases[0], eta_cap=case.param("ViscoCap") or None)
    z, fl = snap["pos"][:, 2], snap["type"] == 3
    wall = z[~fl][z[~fl] < 0].max()                          # the first boundary row (on the analytic wall)
    a = -wall
    snap.arrays["vel"][:, 0] = 0.0
    snap.arrays["vel"][fl, 0] = A.poiseuille_steady(z[fl], a, g, law)
    sim = Simulation(case, resolve_options(case), snap)
    sim.evaluate()
    ace = sim.field_by_idp("ace")[:, 0].astype(np.float64)
    rows = np.round((z[fl] - wall) / dp).astype(int)
    res = {int(k): float(ace[fl][rows == k].mean() / g) for k in np.unique(rows)}
    # the innermost smooth stress: beyond the yield stress and the cap's kink (specific stresses, kinematic law)
    y0 = max([law.yield_stress, *law.kink_stresses]) / g
    return res, a, y0, dp, sim.h


@pytest.mark.parametrize("name", ["CaseHBPoiseuille05", "CaseHBPoiseuille15", "CasePowerLawPoiseuille"])
def test_case_operator_has_the_exact_profile_as_its_steady_state(tmp_path, name):
    """In the sheared interior (5 dp from the wall — rows 1–3 have wall neighbours and row 4 pairs with them — to 4h
    from the plug edge or the cap's kink, where the profile of γ̇ is smooth) the exact profile of the case's law
    is a steady state of the case's viscous operator to 1 % of g at 2a/dp = 50 (measured: at most 0.77 %, HB
    n = 0.5 next to its plug; 1.6 % on row 4, 0.6 … 0.85 % on rows 5–9 before the SPH gradient was divided by its
    lattice factor). With the FDA pair law the
    residual is −3.45 % (n = 0.5) and +3.1 % (n = 1.5) at every resolution: the pair law is not the case's law
    (:func:`fda_lattice_factors`), which is why these cases use the SPH gradient (VelocityGradientType 2)."""
    res, a, y0, dp, h = _case_residual(tmp_path, name)
    band = [k for k in res if 5 <= k and k * dp <= a - y0 - 4 * h]
    assert len(band) >= 6
    worst = max(abs(res[k]) for k in band)
    assert worst < 0.01, {k: round(res[k], 4) for k in band}
