"""The ``gencase`` command through click's CliRunner: outputs, summary, previews, and bad input (one line, exit 2,
file:line and element named, nothing written in OUT)."""

import re

import numpy as np
import pytest
from click.testing import CliRunner

from gencase.cli import main
from gencase_cases import CASES, FLUID, PARAMETERS, TANK, line_of, write_case
from nnsph.case import load_case
from nnsph.rundir import RunDir
from nnsph.snapshot import read_snapshot


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_poiseuille_end_to_end(tmp_path):
    out = tmp_path / "out" / "CasePoiseuilleNN"
    r = run(CASES / "CasePoiseuilleNN" / "CasePoiseuilleNN_Def", out / "CasePoiseuilleNN", "--vtk")   # no .xml
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in out.iterdir())
    assert names == ["CasePoiseuilleNN.npz", "CasePoiseuilleNN.xml", "CasePoiseuilleNN_All.vtp",
                     "CasePoiseuilleNN_Bound.vtp", "CasePoiseuilleNN_Box_Dp.vtk",   # setshapemode dp | bound
                     "CasePoiseuilleNN_Fluid.vtp"]
    s = r.stdout
    assert "particles: 3807 (fixed 648, moving 0, floating 0, fluid 3159)" in s
    for needle in ("dp = 0.025 m", "h = 0.0353553 m", "cs0 = 10 m/s", "B = 14285.7 Pa", "mass 0.625 kg/m",
                   "domain:", "mkbound 1", "mkfluid 0", "mkfluid 1"):
        assert needle in s, needle
    # warnings go to stderr, one line each, located
    for line in r.stderr.splitlines():
        assert re.match(r"gencase: warning: .*CasePoiseuilleNN_Def\.xml:\d+: <\w+>: ", line), line
    # the run directory reader finds the case and its initial state
    rd = RunDir(out)
    assert rd.case.np == 3807 and rd.read(0).n == 3807
    import pyvista as pv
    assert pv.read(out / "CasePoiseuilleNN_Fluid.vtp").n_points == 3159
    assert pv.read(out / "CasePoiseuilleNN_Bound.vtp").n_points == 648


def test_quiet_and_no_vtk(tmp_path):
    case = write_case(tmp_path)
    r = run(case, tmp_path / "o" / "Case.xml", "--quiet")
    assert r.exit_code == 0 and r.stdout == ""
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["Case.npz", "Case.xml"]
    c = load_case(tmp_path / "o" / "Case.xml")
    s = read_snapshot(tmp_path / "o" / "Case.npz")
    assert c.name == "Case" and s.meta["case"] == "Case" and c.np == s.n
    assert set(s.arrays) == {"idp", "pos", "vel", "rho", "mk", "type", "phase", "press"}


def test_dp_override(tmp_path):
    case = write_case(tmp_path)
    r = run(case, tmp_path / "o" / "Case", "--dp", "0.05", "-q")
    assert r.exit_code == 0, r.output
    c = load_case(tmp_path / "o" / "Case.xml")
    assert c.constants.dp == 0.05 and c.count("fluid") == 17 * 11


BAD = [
    ("unknown element", dict(commands=FLUID + TANK.replace("drawbox>", "drawbx>")), "<drawbx>", "drawbx",
     "did you mean 'drawbox'"),
    ("parameter", dict(parameters=PARAMETERS + '\n<parameter key="Shiftng" value="1" />'), 'key="Shiftng"',
     "parameter", "did you mean 'Shifting'"),
    ("dp", dict(dp=-0.1), "<definition", "definition", "dp must be > 0"),
    ("no fluid", dict(commands=TANK), "<constantsdef>", "constantsdef", "the speed of sound is 0 m/s"),
    ("stl", dict(commands=FLUID + TANK + '\n<drawfilestl file="gone.stl" />'), "<drawfilestl", "drawfilestl",
     "no such mesh file"),
]


@pytest.mark.parametrize("what, kw, needle, element, message", BAD, ids=[b[0] for b in BAD])
def test_bad_input_exit_2_nothing_written(tmp_path, what, kw, needle, element, message):
    case = write_case(tmp_path, **kw)
    out = tmp_path / "out"
    r = run(case, out / "Case", "--vtk")
    assert r.exit_code == 2
    assert r.stdout == ""
    err = r.stderr.strip().splitlines()[-1]
    line = line_of(case.read_text(), needle)
    assert err.startswith(f"gencase: error: {case}:{line}: <{element}>: "), err
    assert message in err and "Traceback" not in r.stderr
    assert not out.exists() or not any(out.iterdir())


def test_malformed_and_missing_files(tmp_path):
    bad = tmp_path / "Bad_Def.xml"
    bad.write_text("<case>\n<casedef>\n</case>\n")
    r = run(bad, tmp_path / "o" / "Bad")
    assert r.exit_code == 2 and f"{bad}:3: malformed XML" in r.stderr and len(r.stderr.splitlines()) == 1
    r = run(tmp_path / "Nope_Def", tmp_path / "o" / "Nope")
    assert r.exit_code == 2 and "no such case file" in r.stderr
    assert not (tmp_path / "o").exists()


def test_existing_outputs_survive_a_failed_run(tmp_path):
    good = write_case(tmp_path, "Good")
    out = tmp_path / "o" / "Case"
    assert run(good, out, "-q").exit_code == 0
    before = (tmp_path / "o" / "Case.npz").read_bytes()
    bad = write_case(tmp_path, "Bad", dp=0)
    assert run(bad, out, "-q").exit_code == 2
    assert (tmp_path / "o" / "Case.npz").read_bytes() == before
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["Case.npz", "Case.xml"]


def test_initial_state_matches_case(tmp_path):
    r = run(CASES / "CaseLockGateNN" / "CaseLockGateNN_Def.xml", tmp_path / "LG", "-q")
    assert r.exit_code == 0
    c = load_case(tmp_path / "LG.xml")
    s = read_snapshot(tmp_path / "LG.npz")
    assert c.np == s.n == 10268
    for b in c.blocks:
        assert np.all(s["mk"][b.begin:b.end] == b.mk)
    fluid = s["type"] == 3
    # NN mode: fluid densities start at the phase rhop (plus the hydrostatic increment)
    rhop = np.array([p.rhop for p in c.phases])[s["phase"][fluid]]
    assert np.all(s["rho"][fluid] >= rhop) and np.all(s["rho"][fluid] < rhop * 1.01)


from test_gencase_casedef import BAD as ALL_BAD  # noqa: E402  (every bad-input class of the library tests)


@pytest.mark.parametrize("what, overrides, needle, match", ALL_BAD, ids=[b[0] for b in ALL_BAD])
def test_every_bad_input_class_through_the_cli(tmp_path, what, overrides, needle, match):
    case = write_case(tmp_path, **overrides)
    out = tmp_path / "out"
    r = run(case, out / "Case", "--vtk")
    assert r.exit_code == 2 and r.stdout == "" and "Traceback" not in r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("gencase: error: ")]
    assert len(errors) == 1 and r.stderr.splitlines()[-1] == errors[0]
    where = f"{case}:{line_of(case.read_text(), needle)}: <" if needle else f"{case}:"
    assert errors[0].startswith("gencase: error: " + where), errors[0]
    assert re.search(match, errors[0])
    assert not out.exists()
