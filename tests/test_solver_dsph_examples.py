"""DualSPHysics' own non-Newtonian examples run through gencase → nnsolve: CaseLockGateNN (SPH gradient +
stress divergence, moving gate) and CaseWetDambreak2DNN (two phases, FDA + Morris) at dp = 0.02 (the published
dp is 0.01: 4× fewer particles) for a documented short time (TIME below): no particle lost, every phase's
particle count and mass exactly conserved, all fields finite, the fluid moving. The full runs (dp 0.01 to
TimeMax = 5 s) are `make out/CaseLockGateNN/report/index.html` etc."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gencase.cli import main as gencase_main
from nnsph.case import load_case
from nnsph.snapshot import TYPE_FLUID, read_snapshot
from solver.config import resolve_options
from solver.simulation import Simulation

CASES = Path(__file__).resolve().parents[1] / "cases"
#: simulated time of the test per case [s] (dam-break-like flows: the front has moved several dp by then)
TIME = {"CaseLockGateNN": 0.08, "CaseWetDambreak2DNN": 0.08}


@pytest.mark.parametrize("name", sorted(TIME))
def test_dsph_example_runs_and_conserves_phase_mass(tmp_path, name):
    out = tmp_path / name
    r = CliRunner().invoke(gencase_main, [str(CASES / name / f"{name}_Def"), str(out), "--dp", "0.02", "--quiet"])
    assert r.exit_code == 0, r.output
    case = load_case(str(out) + ".xml")
    snap = read_snapshot(str(out) + ".npz")
    sim = Simulation(case, resolve_options(case), snap)
    fluid0 = snap["type"] == TYPE_FLUID
    phases = np.unique(snap["phase"][fluid0])
    assert phases.size >= 2, "the examples are multiphase"
    count0 = {int(k): int(np.count_nonzero(snap["phase"][fluid0] == k)) for k in phases}
    while sim.t < TIME[name]:
        sim.advance()
    a = sim.snapshot_arrays()
    assert a["idp"].size == snap.n and not sim.excluded
    fl = a["type"] == TYPE_FLUID
    for k in phases:
        # a phase's mass is its particle mass m_k = ρ_k dp^D times its count: conserved iff the count is
        assert int(np.count_nonzero(a["phase"][fl] == k)) == count0[int(k)]
    for key in ("pos", "vel", "rho", "eta"):
        assert np.all(np.isfinite(a[key])), key
    assert np.abs(a["vel"][fl]).max() > 0.01
    assert np.all(a["rho"][fl] > 0.9 * min(p.rhop for p in case.phases))
