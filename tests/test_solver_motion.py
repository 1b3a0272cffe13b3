"""Moving boundaries (``<motion>``, solver/motion.py): exact kinematics of every supported movement against its
closed form, chaining / velocity and phase continuation, errors, and in the solver: moved particles where the
formula puts them (translation through a periodic face, rotation), a resume that equals the uninterrupted run, and
the Couette start-up (Morris et al. 1997) against the series solution."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from nnsph.case import Block
from nnsph.errors import CaseError
from nnsph.snapshot import TYPE_MOVING, Snapshot
from solver import motion
from solver.config import resolve_options
from solver.simulation import Domain, Simulation
from solver_helpers import build, lattice, make_case, newtonian_phase

DEG = math.pi / 180.0


def _motion(body: str, nmov: int = 1, dim: int = 3) -> motion.Motion:
    return motion.parse(f"<motion>{body}</motion>", nmov, dim, "test.xml")


def _obj(movs: str, start: float = 0.0, first: int = 1, finish: str = "") -> str:
    fin = f' finish="{finish}"' if finish else ""
    return f'<objreal ref="0"><begin mov="{first}" start="{start}"{fin}/>{movs}</objreal>'


def _carry(m: motion.Motion, x0, t_end: float, nsteps: int = 97, seed: int = 1, block: int = 0) -> np.ndarray:
    """Points x0 carried from t = 0 to t_end by the step increments of irregular time steps."""
    rng = np.random.default_rng(seed)
    dts = rng.uniform(0.5, 1.5, nsteps)
    dts *= t_end / dts.sum()
    x = np.array(x0, float)
    t = 0.0
    for dt in dts:
        mats, _ = m.increments(t, dt)
        x = motion.apply(mats[block], x)
        t += dt
    return x


def _rotz(theta, p):
    """DualSPHysics' sign about +z: (1, 0, 0) -> (cos θ, -sin θ, 0)."""
    c, s = math.cos(theta), math.sin(theta)
    x, y, z = p
    return np.array([c * x + s * y, -s * x + c * y, z])


AXZ = '<axisp1 x="0" y="0" z="0"/><axisp2 x="0" y="0" z="1"/>'


# -- the rotation matrix: DualSPHysics JMatrix4::MatrixRot, written out as in the reference ----------------------
def _dsph_matrix_rot(ang_deg, p1, p2):
    """JMatrix4::MatrixRot(ang, p1, p2) = T(p1)·Rx·Ry·Rz·Ry⁻¹·Rx⁻¹·T(-p1) with the factors of the reference
    (docs/references.md §D1.6, NN/JMatrix4.h), as 4×4 matrices."""
    rad = ang_deg * DEG
    v = np.asarray(p2, float) - np.asarray(p1, float)
    L, L1 = np.linalg.norm(v), math.hypot(v[1], v[2])
    t, tm1 = np.eye(4), np.eye(4)
    t[:3, 3], tm1[:3, 3] = p1, -np.asarray(p1, float)
    rx, rxm1 = np.eye(4), np.eye(4)
    if L1 == 0:
        rx[1, 1], rx[1, 2], rx[2, 1], rx[2, 2] = 0, 1, -1, 0
        rxm1[1, 1], rxm1[1, 2], rxm1[2, 1], rxm1[2, 2] = 0, -1, 1, 0
    else:
        rx[1, 1], rx[1, 2], rx[2, 1], rx[2, 2] = v[2] / L1, v[1] / L1, -v[1] / L1, v[2] / L1
        rxm1[1, 1], rxm1[1, 2], rxm1[2, 1], rxm1[2, 2] = v[2] / L1, -v[1] / L1, v[1] / L1, v[2] / L1
    ry, rym1 = np.eye(4), np.eye(4)
    ry[0, 0], ry[0, 2], ry[2, 0], ry[2, 2] = L1 / L, v[0] / L, -v[0] / L, L1 / L
    rym1[0, 0], rym1[0, 2], rym1[2, 0], rym1[2, 2] = L1 / L, -v[0] / L, v[0] / L, L1 / L
    rz = np.eye(4)
    c, s = math.cos(rad), math.sin(rad)
    rz[0, 0], rz[0, 1], rz[1, 0], rz[1, 1] = c, s, -s, c
    return t @ rx @ ry @ rz @ rym1 @ rxm1 @ tm1


@pytest.mark.parametrize("p1,p2", [((0, 0, 0), (0, 0, 1)), ((0.3, -0.2, 0.1), (1.1, 0.4, -0.7)),
                                   ((1, 2, 3), (4, 2, 3)), ((0, -0.5, 0), (0, 0.5, 0))])
def test_rotation_matches_dualsphysics_matrix(p1, p2):
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(5, 3))
    for ang in (37.0, -120.0, 5.0):
        ref = _dsph_matrix_rot(ang, p1, p2)
        got = motion.rotation(ang * DEG, p1, p2)
        np.testing.assert_allclose(got, ref[:3], atol=1e-13)
        np.testing.assert_allclose(motion.apply(got, pts), pts @ ref[:3, :3].T + ref[:3, 3], atol=1e-13)
    np.testing.assert_allclose(motion.apply(motion.rotation(90 * DEG, (0, 0, 0), (0, 0, 1)), (1, 0, 0)),
                               (0, -1, 0), atol=1e-15)


# -- closed forms ------------------------------------------------------------------------------------------------
X0 = np.array([[1.0, 0.5, -0.25], [0.0, 2.0, 1.0]])


def test_mvrect_start_and_velocity():
    m = _motion(_obj('<mvrect id="1" duration="-1"><vel x="0.5" y="-1" z="2"/></mvrect>', start=0.3))
    x = _carry(m, X0, 1.7)
    np.testing.assert_allclose(x, X0 + np.array([0.5, -1, 2]) * (1.7 - 0.3), rtol=0, atol=1e-13)
    mats, moved = m.increments(0.0, 0.2)            # before start: no motion
    assert not moved[0] and np.array_equal(mats[0], motion.IDENTITY)


@pytest.mark.parametrize("velini", [True, False])
def test_mvrectace(velini):
    vi = '<velini x="1" y="0" z="-0.5"/>' if velini else ""
    m = _motion(_obj(f'<mvrectace id="1" duration="-1"><ace x="0.2" y="0.4" z="-1"/>{vi}</mvrectace>'))
    v0 = np.array([1, 0, -0.5]) if velini else np.zeros(3)
    t = 2.3
    np.testing.assert_allclose(_carry(m, X0, t), X0 + v0 * t + 0.5 * np.array([0.2, 0.4, -1]) * t * t,
                               atol=1e-12)


def test_chain_mvrect_then_mvrectace_continues_velocity_then_wait():
    m = _motion(_obj('<mvrect id="1" duration="1" next="2"><vel x="1" y="0" z="0"/></mvrect>'
                     '<mvrectace id="2" duration="2" next="3"><ace x="-0.5" y="0" z="0"/></mvrectace>'
                     '<wait id="3" duration="1" next="4"/>'
                     '<mvrect id="4" duration="-1"><vel x="0" y="0" z="3"/></mvrect>'))

    def d(t):
        if t <= 1:
            return np.array([t, 0, 0])
        if t <= 3:
            s = t - 1
            return np.array([1 + s - 0.25 * s * s, 0, 0])
        if t <= 4:
            return np.array([2.0, 0, 0])
        return np.array([2.0, 0, 3 * (t - 4)])

    for t in (0.7, 2.2, 3.6, 5.05):
        np.testing.assert_allclose(_carry(m, X0, t, nsteps=131), X0 + d(t), atol=1e-12, err_msg=f"t={t}")


def test_loop_and_finish():
    """next= loops 1 -> 2 -> 1 (back and forth); begin finish stops the object."""
    m = _motion(_obj('<mvrect id="1" duration="0.5" next="2"><vel x="1" y="0" z="0"/></mvrect>'
                     '<mvrect id="2" duration="0.5" next="1"><vel x="-1" y="0" z="0"/></mvrect>', finish="3.25"))
    tri = lambda t: 0.5 - abs((t % 1.0) - 0.5)        # noqa: E731 (triangle wave of the loop)
    for t in (0.3, 1.8, 2.95):
        np.testing.assert_allclose(_carry(m, X0, t), X0 + [tri(t), 0, 0], atol=1e-12)
    np.testing.assert_allclose(_carry(m, X0, 4.0), X0 + [tri(3.25), 0, 0], atol=1e-12)
    assert not m.increments(3.3, 0.1)[1][0]


def test_long_loop_resumed_late_and_zero_duration_cycle():
    """A run resumed late lays out the loop's thousands of legs at once (a function of time, no history); a
    next= cycle of zero durations is an error."""
    m = _motion(_obj('<mvrect id="1" duration="0.01" next="2"><vel x="1" y="0" z="0"/></mvrect>'
                     '<mvrect id="2" duration="0.01" next="1"><vel x="-1" y="0" z="0"/></mvrect>'))
    mats, moved = m.increments(40.007, 0.005)      # leg 4000 (+x) until 40.01, then leg 4001 (-x)
    np.testing.assert_allclose(mats[0][:, 3], [0.003 - 0.002, 0, 0], atol=1e-9)
    with pytest.raises(CaseError, match="loop without advancing"):
        _motion(_obj('<mvrect id="1" duration="0" next="2"><vel x="1" y="0" z="0"/></mvrect>'
                     '<wait id="2" duration="0" next="1"/>')).increments(0.0, 0.1)


def test_mvrot_and_mvrotace_chain_like_the_impellers():
    """CaseImpellersNN: mvrotace 60°/s² from rest for 5 s, then mvrot 300°/s about z."""
    m = _motion(_obj(f'<mvrotace id="1" duration="5" next="2"><ace ang="60"/>{AXZ}</mvrotace>'
                     f'<mvrot id="2" duration="-1"><vel ang="300"/>{AXZ}</mvrot>'))
    p = [0.1, 0.02, 0.3]
    for t in (2.0, 5.0, 6.3):
        th = (0.5 * 60 * t * t if t <= 5 else 750 + 300 * (t - 5)) * DEG
        np.testing.assert_allclose(_carry(m, p, t, nsteps=301), _rotz(th, p), atol=1e-12)


@pytest.mark.parametrize("velini", [None, 45.0])
def test_mvrotace_continues_or_takes_velini(velini):
    vi = f'<velini ang="{velini}"/>' if velini is not None else ""
    m = _motion(_obj(f'<mvrot id="1" duration="1" next="2" anglesunits="radians"><vel ang="0.5"/>{AXZ}</mvrot>'
                     f'<mvrotace id="2" duration="-1"><ace ang="-20"/>{vi}{AXZ}</mvrotace>'))
    w0 = 0.5 if velini is None else velini * DEG
    t = 2.5
    s = t - 1
    th = 0.5 + w0 * s + 0.5 * (-20 * DEG) * s * s
    p = [0.4, -0.3, 1.0]
    np.testing.assert_allclose(_carry(m, p, t, nsteps=211), _rotz(th, p), atol=1e-12)


@pytest.mark.parametrize("phase", [None, 30.0])
def test_mvrotsinu(phase):
    """θ(t) = A [sin(2πf t + φ) − sin φ] (SloshingMotion: 0.4 Hz, 5° about y)."""
    ph = f'<phase v="{phase}"/>' if phase is not None else ""
    m = _motion(_obj(f'<mvrotsinu id="1" duration="500"><freq v="0.4"/><ampl v="5"/>{ph}'
                     '<axisp1 x="0" y="-0.5" z="0"/><axisp2 x="0" y="0.5" z="0"/></mvrotsinu>'), dim=2)
    phi = (phase or 0.0) * DEG
    p = np.array([[0.45, 0.0, 0.2], [-0.3, 0.0, 0.5]])
    for t in (0.4, 1.9):
        th = 5 * DEG * (math.sin(2 * math.pi * 0.4 * t + phi) - math.sin(phi))
        ref = motion.apply(_dsph_matrix_rot(th / DEG, (0, -0.5, 0), (0, 0.5, 0))[:3], p)
        np.testing.assert_allclose(_carry(m, p, t, nsteps=157), ref, atol=1e-12)
    assert np.all(_carry(m, p, 1.0)[:, 1] == 0.0)        # stays in the plane


def test_mvrectsinu_and_phase_continuation():
    m = _motion(_obj('<mvrectsinu id="1" duration="0.6" next="2"><freq x="1.5" y="0" z="0.5"/>'
                     '<ampl x="0.1" y="0" z="0.2"/><phase x="90" y="0" z="0"/></mvrectsinu>'
                     '<mvrectsinu id="2" duration="-1"><freq x="1.5" y="0" z="0.5"/>'
                     '<ampl x="0.1" y="0" z="0.2"/></mvrectsinu>'))

    def d(t):       # phase carried over: the same sinusoid continued
        ph = np.array([math.pi / 2, 0, 0])
        w = 2 * math.pi * np.array([1.5, 0, 0.5])
        return np.array([0.1, 0, 0.2]) * (np.sin(ph + w * t) - np.sin(ph))

    for t in (0.5, 1.3):
        np.testing.assert_allclose(_carry(m, X0, t), X0 + d(t), atol=1e-12)


def test_mvcir_translates_along_a_circle_without_turning():
    m = _motion(_obj(f'<mvcir id="1" duration="-1"><vel ang="90"/><ref x="1" y="0" z="0"/>{AXZ}</mvcir>'))
    t = 0.7
    shift = _rotz(90 * DEG * t, (1, 0, 0)) - np.array([1, 0, 0])
    np.testing.assert_allclose(_carry(m, X0, t), X0 + shift, atol=1e-12)


def test_mvnull_stops():
    m = _motion(_obj('<mvrect id="1" duration="1" next="2"><vel x="1" y="0" z="0"/></mvrect><mvnull id="2"/>'))
    np.testing.assert_allclose(_carry(m, X0, 3.0), X0 + [1, 0, 0], atol=1e-12)
    assert not m.increments(1.5, 0.1)[1][0]


@pytest.mark.parametrize("body", [
    '<mvrect id="1" duration="-1"><vel x="0.5" y="-1" z="2"/></mvrect>',
    '<mvrectace id="1" duration="-1"><ace x="0.2" y="0.4" z="-1"/><velini x="1" y="0" z="0"/></mvrectace>',
    '<mvrectsinu id="1" duration="-1"><freq x="1.5" y="0" z="0.5"/><ampl x="0.1" y="0" z="0.2"/></mvrectsinu>',
    '<mvrot id="1" duration="-1"><vel ang="90"/><axisp1 x="0.2" y="0" z="0"/><axisp2 x="1" y="1" z="1"/></mvrot>',
    f'<mvrotace id="1" duration="-1"><ace ang="60"/><velini ang="-30"/>{AXZ}</mvrotace>',
    f'<mvrotsinu id="1" duration="-1"><freq v="0.4"/><ampl v="25"/><phase v="10"/>{AXZ}</mvrotsinu>',
    f'<mvcir id="1" duration="-1"><vel ang="90"/><ref x="1" y="0" z="0"/>{AXZ}</mvcir>',
])
def test_velocity_field_is_the_time_derivative_of_the_motion(body):
    """The instantaneous velocity (the initial wall velocity of a run) = d/dt of the motion (forward difference of
    the step increment over 1e-6 s)."""
    m = _motion(_obj(body))
    eps = 1e-6
    for t in (0.3, 1.1):
        f = m.velocities(t)[0]
        v = X0 @ f[:, :3].T + f[:, 3]
        mats, _ = m.increments(t, eps)
        np.testing.assert_allclose(v, (motion.apply(mats[0], X0) - X0) / eps, atol=2e-5)
        assert np.abs(v).max() > 0.05
    assert not np.any(_motion(_obj(body, start=2.0)).velocities(1.0))      # at rest before the start


@pytest.mark.parametrize("body,where", [
    ('<mvrectfile id="1" duration="1"><file name="a.dat" fields="2" fieldtime="0" fieldx="1"/></mvrectfile>',
     "<mvrectfile>"),
    (f'<mvcirace id="1" duration="1"><ace ang="1"/><ref x="1" y="0" z="0"/>{AXZ}</mvcirace>', "<mvcirace>"),
    ('<mvrect id="1" duration="1" next="7"><vel x="1" y="0" z="0"/></mvrect>', "id=7"),
    ('<mvrect id="1" duration="-2"><vel x="1" y="0" z="0"/></mvrect>', "duration"),
    (f'<mvrot id="1" duration="1"><vel ang="1"/>{AXZ}</mvrot>', "parallel to y"),
    ('<mvrect id="1" duration="1"><vel x="1" y="2" z="0"/></mvrect>', "x-z plane"),
])
def test_unsupported_or_bad_motion_is_a_located_error(body, where):
    with pytest.raises(CaseError) as exc:
        _motion(_obj(body), dim=2)
    msg = str(exc.value)
    assert msg.startswith("test.xml:") and where in msg and "\n" not in msg


def test_every_moving_block_needs_an_objreal():
    with pytest.raises(CaseError, match="moving block 1 has no <objreal>"):
        _motion(_obj('<mvrect id="1" duration="1"><vel x="1" y="0" z="0"/></mvrect>'), nmov=2)


# -- in the solver -----------------------------------------------------------------------------------------------
def _plate_case(motion_body: str, periodic: bool, dp=0.02, step="2"):
    """2D: a fluid layer between a fixed bottom plate and a moving top plate (3 rows each); optionally periodic
    in x. Returns (case, snapshot) with the top plate as moving block 0."""
    n = 10
    L = n * dp
    params = {"StepAlgorithm": int(step), "ViscoTreatment": 2, "Visco": 1e-3, "RheologyTreatment": 2,
              "TimeMax": 1.0, "TimeOut": 0.1, "DtFixed": 2e-4}
    if periodic:
        params["XPeriodicIncZ"] = 0.0
    case = make_case(name="Plate", dp=dp, gravity=(0, 0, 0), cs0=2.0, parameters=params,
                     phases=[newtonian_phase(visco=1e-3, csound=2.0)],
                     domain=((-0.5 * dp, 0, -3 * dp), (L - 0.5 * dp, 0, L + 3 * dp)) if periodic else
                     ((-1.0, 0, -1.0), (1.0, 0, 1.0)))
    xmax = (n - 1) * dp
    bottom = lattice((0, 0, -2 * dp), (xmax, 0, 0), dp)
    top = lattice((0, 0, L), (xmax, 0, L + 2 * dp), dp)
    fluid = lattice((0, 0, dp), (xmax, 0, L - dp), dp)
    case, snap = build(case, [{"kind": "fixed", "pos": bottom}, {"kind": "fixed", "pos": top, "mkrel": 1},
                              {"kind": "fluid", "pos": fluid}])
    b = case.blocks[1]
    case.blocks[1] = Block("moving", b.mkrel, b.mk, b.begin, b.count, refmotion=0)
    snap.arrays["type"][b.begin:b.end] = TYPE_MOVING
    case.motion_xml = f"<motion>{motion_body}</motion>"
    return case, snap


def _advance(sim: Simulation, n: int) -> None:
    for _ in range(n):
        sim.advance()


def _by_idp(sim: Simulation) -> dict:
    """The real particles sorted by idp (snapshot arrays)."""
    return sim.snapshot_arrays(with_shear=False)


@pytest.mark.parametrize("step", ["1", "2"])
def test_moved_plate_is_where_the_formula_says_through_the_periodic_face(step):
    U = 0.7     # m/s: the plate crosses the 0.2 m period in 0.29 s
    case, snap = _plate_case(_obj(f'<mvrect id="1" duration="-1"><vel x="{U}" y="0" z="0"/></mvrect>',
                                  start=0.01), periodic=True, step=step)
    sim = Simulation(case, resolve_options(case), snap)
    x0 = snap.arrays["pos"].copy()
    assert np.all(sim.snapshot_arrays(with_shear=False)["vel"] == 0.0)      # the plate starts at t = 0.01 s
    _advance(sim, 400)
    a = _by_idp(sim)
    mov = a["type"] == TYPE_MOVING
    L = sim.domain.length[0]
    expect = x0[mov, 0] + U * (sim.t - 0.01)
    lo = sim.domain.lo[0]
    wrapped = lo + np.mod(expect - lo, L)
    np.testing.assert_allclose(a["pos"][mov, 0], wrapped, atol=1e-10)
    np.testing.assert_array_equal(a["pos"][mov, 2], x0[mov, 2])
    np.testing.assert_allclose(a["vel"][mov, 0], U, rtol=1e-6)
    fixed = (a["type"] != TYPE_MOVING) & (a["phase"] == 0) & (np.arange(a["idp"].size) < case.blocks[0].count)
    np.testing.assert_array_equal(a["pos"][fixed], x0[fixed])
    assert np.all(a["vel"][fixed] == 0.0)


def test_a_fresh_run_starts_with_the_wall_velocity():
    """At t0 the moving particles get the motion's velocity (the first force evaluation sees the moving wall)."""
    case, snap = _plate_case(_obj('<mvrect id="1" duration="-1"><vel x="0.3" y="0" z="0"/></mvrect>'), periodic=True)
    sim = Simulation(case, resolve_options(case), snap)
    a = sim.snapshot_arrays(with_shear=False)
    mov = a["type"] == TYPE_MOVING
    assert np.all(a["vel"][mov] == np.float32(0.3) * np.array([1, 0, 0], np.float32))
    assert np.all(a["vel"][~mov] == 0.0) and np.all(snap.arrays["vel"] == 0.0)


def test_rotating_plate_and_resume_equals_uninterrupted():
    """A plate turning about y (mvrotace from rest): positions = R(θ(t))·x0 after N steps; velocities = the chord
    Δx/dt of the last step; a run stopped, written and resumed moves exactly like an uninterrupted one."""
    body = _obj('<mvrotace id="1" duration="-1"><ace ang="400"/>'
                '<axisp1 x="0.09" y="1" z="0.22"/><axisp2 x="0.09" y="-1" z="0.22"/></mvrotace>')
    case, snap = _plate_case(body, periodic=False)
    opts = resolve_options(case)
    sim = Simulation(case, opts, snap)
    x0 = snap.arrays["pos"].copy()
    _advance(sim, 150)
    mid = sim.snapshot_arrays(with_shear=False)
    meta = {**case.meta(), **sim.state_meta()}
    t_mid = sim.t
    _advance(sim, 150)
    a = _by_idp(sim)
    mov = a["type"] == TYPE_MOVING
    th = 0.5 * 400 * DEG * sim.t ** 2
    ref = motion.apply(_dsph_matrix_rot(th / DEG, (0.09, 1, 0.22), (0.09, -1, 0.22))[:3], x0[mov])
    np.testing.assert_allclose(a["pos"][mov], ref, atol=1e-11)
    prev = motion.apply(_dsph_matrix_rot(0.5 * 400 * (sim.t - sim.last_dt) ** 2, (0.09, 1, 0.22),
                                         (0.09, -1, 0.22))[:3], x0[mov])
    np.testing.assert_allclose(a["vel"][mov], (ref - prev) / sim.last_dt, rtol=1e-5, atol=1e-6)
    # resume from the mid state
    sim2 = Simulation(case, opts, Snapshot(mid, meta), Domain.from_meta(meta["domain"]))
    assert sim2.t == t_mid
    _advance(sim2, 150)
    b = _by_idp(sim2)
    np.testing.assert_array_equal(b["pos"], a["pos"])
    np.testing.assert_array_equal(b["vel"], a["vel"])


def test_couette_startup_coarse_against_the_series(tmp_path):
    """CaseCouetteStartupCoarse (L/dp = 20) through gencase → nnsolve → nnpost compare: rel. L2 of the velocity
    profile against the Morris start-up series at t = 0.225 s (Part 10; threshold 3 %) and the steady profile at
    t = 1 s (2 %). Measured: 0.50 % and 0.32 %."""
    from click.testing import CliRunner
    from gencase.cli import main as gencase_main
    from postprocess.compare import compare
    from solver.run import RunRequest, run

    from gencase_cases import CASES
    out = tmp_path / "CaseCouetteStartupCoarse"
    r = CliRunner().invoke(gencase_main, [str(CASES / "CaseCouetteStartupCoarse" / "CaseCouetteStartupCoarse_Def"),
                                          str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    run(RunRequest(str(out), str(tmp_path / "run"), quiet=True))
    transient = compare(tmp_path / "run", "couette", part=10)
    steady = compare(tmp_path / "run", "couette")
    e_tr, e_st = transient["metrics"]["rel_l2"], steady["metrics"]["rel_l2"]
    assert transient["part"] == "Part_0010.npz" and abs(transient["time"] - 0.225) < 0.01
    assert e_tr < 0.03 and e_st < 0.02, (e_tr, e_st)
    shutil.rmtree(tmp_path / "run" / "data")
