"""Solver physics against exact results: operator consistency on lattices, density diffusion in hydrostatic
balance, conservation laws, a hydrostatic tank, Newtonian Poiseuille start-up and a dam break (coarse; the full
resolutions are marked slow)."""

import math

import numpy as np
import pytest

from solver import integrators
from solver.config import resolve_options
from solver.simulation import Simulation
from solver_helpers import (build, channel_case, dambreak_case, hydrostatic_rho, lattice, make_case,
                            periodic_box, profile_error, tank_case)


def _sim(case, snap):
    return Simulation(case, resolve_options(case), snap)


def _fluid_block(n=30, dp=0.02, params=None, coefh=1.0, kernel=2, gravity=(0, 0, -9.81), cs0=30.0):
    """A free block of fluid at rest in hydrostatic balance (surface at n·dp), no walls."""
    p = {"Kernel": kernel, "Visco": 0.0}
    p.update(params or {})
    case = make_case(dp=dp, coefh=coefh, gravity=gravity, cs0=cs0, parameters=p,
                     domain=((-1.0, 0.0, -1.0), (2.0, 0.0, 2.0)))
    pos = lattice((0, 0, 0), ((n - 1) * dp, 0, (n - 1) * dp), dp)
    c = case.constants
    rho = hydrostatic_rho(pos[:, 2], (n - 0.5) * dp, c.rhop0, c.b, c.gamma, g=-gravity[2])
    return build(case, [{"kind": "fluid", "pos": pos, "rho": rho}])


def _by_idp(sim, name):
    return sim.field_by_idp(name)


def _interior(snap, margin):
    x, z = snap["pos"][:, 0], snap["pos"][:, 2]
    return (x > x.min() + margin) & (x < x.max() - margin) & (z > z.min() + margin) & (z < z.max() - margin)


# -- operators on lattices -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kernel", [2, 1])
def test_pressure_gradient_balances_gravity(kernel):
    """-(1/ρ)∇P of the SPH pressure term cancels g in a hydrostatic block (interior): divided by the lattice factor
    c it is exact for a linear pressure on the lattice, so what is left is the O(P/ρc²) error of the (P_i + P_j)
    form with a stiff EOS (measured 0.12 % Wendland, 0.13 % cubic; 0.8 % without 1/c); horizontal forces vanish by
    symmetry."""
    case, snap = _fluid_block(kernel=kernel, cs0=100.0)
    sim = _sim(case, snap)
    sim.evaluate()
    ace = _by_idp(sim, "ace")
    inner = _interior(snap, 3 * sim.h)
    az = ace[inner, 2] / 9.81
    assert abs(az.mean()) < 0.003 and az.std() < 0.002
    assert np.abs(ace[inner, 0]).max() < 1e-4 * 9.81


def test_morris_operator_quadratic_profile():
    """The Morris term of u(z) = A z² equals ν ∇²u = 2Aν in the interior (exactly, up to round-off, on the lattice
    the operator is normalised with), and the artificial viscosity of a rigid translation is zero."""
    nu, A = 0.1, 3.0
    case, snap = periodic_box(n=24, axes="X", params={"ViscoTreatment": 2, "Visco": nu, "DensityDT": 0})
    snap.arrays["vel"][:, 0] = A * snap["pos"][:, 2] ** 2
    sim = _sim(case, snap)
    sim.evaluate()
    ace = _by_idp(sim, "ace")
    z = snap["pos"][:, 2]
    inner = (z > 3 * sim.h) & (z < z.max() - 3 * sim.h)
    ratio = ace[inner, 0] / (2 * A * nu)
    assert ratio.mean() == pytest.approx(1.0, abs=2e-4)
    assert ratio.std() < 2e-4
    case, snap = periodic_box(n=16, params={"ViscoTreatment": 1, "Visco": 0.5, "DensityDT": 0})
    snap.arrays["vel"][:] = (0.3, 0.0, -0.2)
    sim = _sim(case, snap)
    sim.evaluate()
    assert np.abs(_by_idp(sim, "ace")).max() < 1e-9


def test_laminar_stability_limit_is_the_checkerboard_eigenvalue():
    """The laminar operator applied to the checkerboard mode u = (-1)^(i+k) gives a = -λu; the explicit limit
    2/λ is what kernels.laplacian_stability_limit predicts (used to warn about unstable RelaxationDt)."""
    from nnsph.kernels import laplacian_stability_limit
    nu, dp = 0.1, 0.02
    case, snap = periodic_box(n=16, dp=dp, params={"ViscoTreatment": 2, "Visco": nu, "DensityDT": 0})
    ij = np.round(snap["pos"][:, [0, 2]] / dp - 0.5).astype(int)
    sign = np.where(ij.sum(axis=1) % 2 == 0, 1.0, -1.0)
    snap.arrays["vel"][:, 0] = 0.01 * sign
    sim = _sim(case, snap)
    sim.evaluate()
    lam = -_by_idp(sim, "ace")[:, 0].astype(float) / (0.01 * sign)
    assert lam.std() < 1e-4 * lam.mean()
    assert 2.0 / lam.mean() * nu / sim.h ** 2 == pytest.approx(laplacian_stability_limit(2, 2, sim.h, dp), rel=1e-5)


@pytest.mark.parametrize("mode", [2, 3])
def test_fourtakas_ddt_vanishes_in_hydrostatic_balance(mode):
    """With the fluid at rest the continuity term is zero, so dρ/dt is the diffusion term alone. Fourtakas' term
    (DDT 2/3) removes the hydrostatic part: it is small everywhere (also at the free surface, where the kernel is
    truncated), whereas Molteni's (DDT 1) diffuses the hydrostatic density gradient there."""
    rates = {}
    for m in (1, mode):
        case, snap = _fluid_block(params={"DensityDT": m, "DensityDTvalue": 0.1})
        sim = _sim(case, snap)
        sim.evaluate()
        rates[m] = _by_idp(sim, "ar").astype(float)
    assert np.abs(rates[1]).max() > 0
    assert np.sqrt((rates[mode] ** 2).mean()) < 0.05 * np.sqrt((rates[1] ** 2).mean())


def test_shifting_sums_on_a_lattice():
    """∇C = Σ V ∇W vanishes inside a regular lattice and w = -Σ V x·∇W ≈ D there, falls below TFS = 1.5 at the
    free surface; a particle pushed towards a neighbour is shifted away from it."""
    case, snap = _fluid_block(params={"Shifting": 1, "ShiftCoef": -2.0, "ShiftTFS": 1.5}, gravity=(0, 0, 0))
    snap.arrays["rho"][:] = 1000.0
    k = int(np.argmin(np.linalg.norm(snap["pos"] - (0.3, 0, 0.3), axis=1)))
    snap.arrays["pos"][k, 0] += 0.3 * case.constants.dp
    sim = _sim(case, snap)
    sim.evaluate()
    shs = _by_idp(sim, "shs")
    inner = _interior(snap, 3 * sim.h)
    far = inner & (np.linalg.norm(snap["pos"] - snap["pos"][k], axis=1) > 2.5 * sim.h)
    assert np.abs(shs[far, :3]).max() < 1e-3 / case.constants.dp
    assert shs[far, 3] == pytest.approx(2.0, abs=0.03)
    top = snap["pos"][:, 2] > snap["pos"][:, 2].max() - 1e-9
    assert shs[top, 3].max() < 1.5
    # the displaced particle: ∇C points to the crowded side (+x), δr = ShiftCoef·h·|v|·dt·∇C points away (-x)
    assert shs[k, 0] > 0
    dx, dy, dz = integrators.shift_displacement(shs, k, 1.0, 1e-3, -2.0 * sim.h, 2, 1.5, 0.1 * case.constants.dp)
    assert dx < 0 and abs(dz) < 1e-3 * abs(dx)


# -- conservation ----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("visco", [(1, 0.1), (2, 1e-3)])
def test_momentum_conserved_in_periodic_box(visco):
    """A doubly periodic box without walls or gravity, random velocities: the total momentum Σ m v is conserved to
    float32 round-off (pair forces are antisymmetric, across periodic faces too); the mass is exactly constant."""
    vt, vv = visco
    case, snap = periodic_box(n=20, jitter=0.2, vel_amp=0.5, params={"ViscoTreatment": vt, "Visco": vv,
                                                                       "DensityDT": 2})
    sim = _sim(case, snap)
    m = sim.tab.mass[0]

    def momentum():
        p = sim.p
        real = p.img[: p.m] == 0
        return m * p.vel[: p.m][real].astype(np.float64).sum(axis=0), m * np.abs(p.vel[: p.m][real]).sum()

    p0, scale = momentum()
    for _ in range(100):
        sim.advance()
    p1, _ = momentum()
    assert sim.n_real == snap.n
    assert np.abs(p1 - p0).max() < 1e-6 * scale
    moved = np.abs(sim.snapshot_arrays(with_shear=False)["vel"] - snap["vel"]).max()
    assert moved > 1e-3          # the velocities did change: forces were acting


# -- hydrostatic tank ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("algo", [2, 1])
def test_hydrostatic_tank(algo):
    """A 2D tank filled to H = 0.31 m settles to p = ρg(H - z) within 1 % of ρgH at every fluid particle (the
    free-surface row and the rows next to the DBC walls included), with residual speeds below 1e-3 sqrt(gH), at the
    default smoothing length h = √2·dp (DDT 3; artificial viscosity 0.2 damps the column's acoustic modes, the
    equilibrium does not depend on it). Measured: 0.71 % (0.92 % before the pressure gradient was divided by its
    lattice factor), 5.2e-4 sqrt(gH)."""
    case, snap = tank_case(dp=0.02, width=0.4, height=0.45, fluid_h=0.3,
                           params={"DensityDT": 3, "Visco": 0.2, "StepAlgorithm": algo})
    sim = _sim(case, snap)
    while sim.t < 1.5:
        sim.advance()
    a = sim.snapshot_arrays(with_shear=False)
    f = a["type"] == 3
    H = 0.3 + 0.5 * case.constants.dp
    g = 9.81
    err = np.abs(a["press"][f] - 1000 * g * (H - a["pos"][f, 2])).max() / (1000 * g * H)
    vmax = np.linalg.norm(a["vel"][f], axis=1).max() / math.sqrt(g * H)
    assert f.sum() == (snap["type"] == 3).sum()
    assert err < 0.01, f"pressure error {err:.4f} of rho g H"
    assert vmax < 1e-3, f"residual speed {vmax:.2e} sqrt(gH)"


# -- Poiseuille -----------------------------------------------------------------------------------------------------

def test_poiseuille_startup_coarse():
    """CasePoiseuille at dp = 0.05 (20 particles across): rel. L2 of the binned profile against the Morris series
    with the walls at the first boundary rows (z = 0, 1) ≤ 2 % at t = 0.5 and 1 s."""
    case, snap = channel_case(dp=0.05)
    sim = _sim(case, snap)
    for t_check, tol in ((0.5, 0.02), (1.0, 0.02)):
        while sim.t < t_check:
            sim.advance()
        a = sim.snapshot_arrays(with_shear=False)
        f = a["type"] == 3
        err = profile_error(a["pos"][f, 2], a["vel"][f, 0], 0.05, sim.t, 0.1, 0.1, 1.0)
        assert err < tol, f"t={sim.t:.3f}: rel. L2 {err:.4f}"


# -- dam break ------------------------------------------------------------------------------------------------------

def _dambreak_fronts(dp, t_end, dt_sample=0.01):
    """Run the dam break of :func:`dambreak_case` to ``t_end``; the front x_f(t) = max fluid x + dp/2 measured from
    the column's back wall (x = dp/2, midway between the boundary row and the first fluid row) every
    ``dt_sample``, and the metrics of :func:`postprocess.benchmarks.dambreak.dambreak_front_errors`."""
    from postprocess.benchmarks.dambreak import dambreak_front_errors
    case, snap = dambreak_case(dp=dp)
    sim = _sim(case, snap)
    x_wall = 0.5 * dp
    ts, xs = [], []
    for t in np.arange(0.0, t_end + 1e-9, dt_sample):
        while sim.t < t:
            sim.advance()
        p = sim.p
        fl = (p.ph[: p.m] != sim.nph) & (p.img[: p.m] == 0)
        ts.append(sim.t)
        xs.append(p.pos[: p.m, 0][fl].max() + 0.5 * dp - x_wall)
    return dambreak_front_errors(ts, xs, t_max=t_end), sim


def _check_dambreak(m, sim):
    assert m["below_ritter"]
    assert sim.n_real == sim.np0
    # the time-origin-free measures (docs/references.md §1(g), docs/solver.md "Dam break")
    assert abs(m["front_speed_error"]) < 0.05, f"front speed {m['front_speed']:.3f} vs {m['front_speed_data']:.3f}"
    assert m["front_error_release_corrected"] < 0.10, m
    # the raw comparison: the front leads the data by 14-17 % at t = 0.27 s at every dp (the experiment's slow
    # start, see the docs); a regression beyond that fails
    assert m["front_error"] < 0.20, f"max front error {m['front_error']:.3f}"


def test_dambreak_front_coarse():
    """2D dam break at dp = 0.04 (L/dp = 25), t ≤ 0.67 s: the front stays behind Ritter's ideal-fluid front
    x = L + 2 sqrt(gH) t; its speed over t ≥ 0.26 s is within 5 % of Koshizuka & Oka's (1996) (measured -0.9 %),
    with the experiment's gate-release delay the max front error is < 10 % (8.3 %), raw < 20 % (14.0 %); no particle
    is lost."""
    m, sim = _dambreak_fronts(0.04, 0.67)
    _check_dambreak(m, sim)


@pytest.mark.slow
def test_dambreak_front_full_resolution():
    """The issue's dam break at dp = 0.01 (L/dp = 100): speed +1.9 %, release-corrected 7.1 %, raw 16.8 %."""
    m, sim = _dambreak_fronts(0.01, 0.67)
    _check_dambreak(m, sim)


def test_momentum_conserved_3d_periodic_box():
    """The same in 3D, periodic in x, y and z (edge and corner images)."""
    from solver_helpers import build, lattice, make_case
    rng = np.random.default_rng(2)
    dp, n = 0.02, 8
    case = make_case(dim=3, dp=dp, cs0=20.0, gravity=(0, 0, 0),
                     parameters={"XYPeriodic": 0.0, "ZPeriodicIncX": 0.0, "DensityDT": 3, "Visco": 0.1},
                     domain=((-dp, -dp, -dp), ((n + 1) * dp,) * 3))
    pos = lattice((0.5 * dp,) * 3, ((n - 0.5) * dp,) * 3, dp, dim=3)
    pos += rng.uniform(-0.2, 0.2, pos.shape) * dp
    case, snap = build(case, [{"kind": "fluid", "pos": pos, "vel": rng.uniform(-0.5, 0.5, pos.shape)}])
    sim = _sim(case, snap)
    assert sim.domain.periodic.all()
    m = sim.tab.mass[0]
    p0 = m * snap["vel"].astype(np.float32).astype(np.float64).sum(axis=0)
    for _ in range(30):
        sim.advance()
    a = sim.snapshot_arrays(with_shear=False)
    assert a["idp"].size == snap.n
    assert np.abs(m * a["vel"].sum(axis=0) - p0).max() < 1e-6 * m * np.abs(snap["vel"]).sum()
    assert np.abs(a["vel"] - snap["vel"]).max() > 1e-3


@pytest.mark.slow
def test_casepoiseuille_full(tmp_path):
    """DualSPHysics' CasePoiseuille (dp = 0.025, 40 particles across) through gencase and nnsolve: rel. L2 ≤ 2 %
    against the Morris series at t = 1, 2 and 5 s (walls at z = 0 and z = 1: the first boundary rows)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from nnsph.snapshot import list_parts, read_snapshot
    from solver.run import RunRequest, run
    root = Path(__file__).resolve().parent.parent
    gencase = shutil.which("gencase", path=str(Path(sys.executable).parent))
    base = tmp_path / "CasePoiseuille"
    subprocess.run([gencase, str(root / "cases" / "CasePoiseuille" / "CasePoiseuille_Def"), str(base), "-q"],
                   check=True)
    out = run(RunRequest(str(base), str(tmp_path / "run"), quiet=True, overrides={"TimeOut": 1.0}))
    errors = {}
    for p in list_parts(out / "data")[1:]:
        s = read_snapshot(p)
        f = s["type"] == 3
        errors[round(s.time)] = profile_error(s["pos"][f, 2], s["vel"][f, 0], 0.025, s.time, 0.1, 0.1, 1.0)
    assert errors[1] < 0.02 and errors[2] < 0.02 and errors[5] < 0.02, errors
