"""The Lapillonne et al. (2025) Poiseuille A/B metrics of ``nnpost compare --analytic poiseuille`` (docs/references.md
§1(c), §3) on synthetic run directories (no solver): the plug velocity, the start-up centre-velocity history
u_c(t) against ``lapillonne_poiseuille_centreline_history.csv`` and the early core acceleration. Parts that follow
the reference exactly give 0, parts scaled by 1.02 give 0.02; a run without early parts reports no acceleration.

The runs are laid out like CaseLapillonneACoarse (test_compare.make_run: walls = the first boundary rows at z = 0
and 2a = 1e-3 m, fluid rows z = k·dp, one on the centre line), law HBP ρ = 1000, visco = 1e-6, tau_yield = 1e-4,
m = 10 or 100 s, body force g = 1 along x."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from nnsph.errors import NnsphError
from nnsph.rundir import RunDir
from nnsph.snapshot import TYPE_FLUID, part_name, write_snapshot
from postprocess import analytic as A
from postprocess.benchmarks.lapillonne import startup_metrics, startup_reference
from postprocess.compare import compare, run_compare
from postprocess.refdata import load_reference_csv, reference_path
from postprocess.report import build_report
from test_compare import hbp_phase, make_run

HIST = load_reference_csv(reference_path("lapillonne_poiseuille_centreline_history.csv"))[1]
A_HALF, DP = 5e-4, 5e-5


def lapillonne_run(path, times, m=10.0, factor=1.0, uc_of_t=None, tau_yield=1e-4, dp=DP, steady=False):
    """A run whose part i (time times[i]) holds u(z) = factor·u_c(t)·shape(z): shape = the exact steady HBP
    profile / its centre value, u_c = the reference column of m (PCHIP between the data points, exact at them);
    ``steady``: the last part holds factor·(the exact steady profile)."""
    law = A.Law.hbp(1e-6, tau_yield, m)
    col = HIST[f"uc_hbp_m{m:g}"]
    uc_of_t = uc_of_t or PchipInterpolator(HIST["t"], col)
    rd = make_run(Path(path), [hbp_phase(nu=1e-6, ty=tau_yield, m=m)], H=2 * A_HALF, dp=dp,
                  gravity=(1.0, 0.0, 0.0), u=lambda z: 0 * z, nx=4)
    base = rd.read(0)
    arrays = {k: np.array(v) for k, v in base.arrays.items()}
    fl = arrays["type"] == TYPE_FLUID
    z = arrays["pos"][fl, 2]
    u_steady = A.poiseuille_steady(z - A_HALF, A_HALF, 1.0, law)
    uc_steady = float(A.poiseuille_steady(np.array([0.0]), A_HALF, 1.0, law)[0])
    for old in (rd.path / "data").glob("Part_*.npz"):
        old.unlink()
    for i, t in enumerate(times):
        vel = np.zeros_like(arrays["vel"])
        vel[fl, 0] = factor * (u_steady if steady and i == len(times) - 1 else float(uc_of_t(t)) * u_steady / uc_steady)
        write_snapshot(rd.path / "data" / part_name(i), dict(arrays, vel=vel), dict(base.meta, time=float(t), step=i))
    return RunDir(rd.path)                                             # a fresh listing of the parts


def data_times(targets):
    """The reference data's own sample times nearest to ``targets`` (u_c exact there, no interpolation)."""
    return [0.0] + sorted({float(HIST["t"][np.argmin(np.abs(HIST["t"] - t))]) for t in targets})


EARLY = data_times([0.001, 0.002, 0.003, 0.004, 0.0048, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0])


@pytest.mark.parametrize("m", [10.0, 100.0])
def test_history_exact_gives_zero(tmp_path, m):
    res = compare(lapillonne_run(tmp_path / "run", EARLY, m=m), "poiseuille")
    mt = res["metrics"]
    assert mt["uc_history_column"] == f"uc_hbp_m{m:g}" and res["parameters"]["uc_history"] == f"uc_hbp_m{m:g}"
    assert mt["uc_history_max_rel_error"] < 1e-12
    assert mt["uc_history_parts"] == 7 and mt["uc_history_t_first"] == pytest.approx(0.01, rel=0.03)
    assert mt["core_acceleration_parts"] == 5
    assert mt["core_acceleration_rel_error"] < 1e-12
    # the reference's own slope over 1 … 5 ms is 6 % below the plug theory g − τ_y/(ρa) = 0.8 m/s²
    assert mt["core_acceleration_theory"] == pytest.approx(0.8, rel=1e-12)
    assert mt["core_acceleration_ref"] == pytest.approx(0.751, abs=0.002)
    assert mt["core_acceleration_theory_rel_error"] == pytest.approx(0.061, abs=0.003)
    for key in ("uc_history_max_rel_error", "core_acceleration_rel_error", "plug_velocity_rel_error"):
        assert res["checks"][key]["pass"], key
    assert res["checks"]["uc_history_max_rel_error"]["threshold"] == 0.03
    assert res["checks"]["core_acceleration_rel_error"]["threshold"] == 0.10
    hist = load_reference_csv(res["files"]["history"])[1]
    assert list(hist) == ["t", "uc_sph", "uc_ref", "rel_error", "count"]
    np.testing.assert_allclose(hist["t"], EARLY)
    assert np.all(hist["count"] == 4)                                  # the centre row: one particle per column
    ref = load_reference_csv(res["files"]["history_ref"])[1]
    assert ref["t"][-1] >= EARLY[-1] and ref["t"][-2] < EARLY[-1]


def test_history_perturbed_by_two_percent(tmp_path):
    res = compare(lapillonne_run(tmp_path / "run", EARLY, factor=1.02), "poiseuille")
    mt = res["metrics"]
    assert mt["uc_history_max_rel_error"] == pytest.approx(0.02, rel=1e-9)
    assert mt["uc_history_mean_rel_error"] == pytest.approx(0.02, rel=1e-9)
    assert mt["core_acceleration_rel_error"] == pytest.approx(0.02, rel=1e-9)
    assert mt["core_acceleration_sph"] == pytest.approx(1.02 * mt["core_acceleration_ref"], rel=1e-12)
    assert res["checks"]["uc_history_max_rel_error"]["pass"]                   # 2 % < 3 %
    # one part 5 % low at t ≈ 0.2 s: the max (and its time) picks it up
    t5 = EARLY[-3]
    f = PchipInterpolator(HIST["t"], HIST["uc_hbp_m10"])
    res = compare(lapillonne_run(tmp_path / "one", EARLY, uc_of_t=lambda t: f(t) * (0.95 if t == t5 else 1.0)),
                  "poiseuille")
    assert res["metrics"]["uc_history_max_rel_error"] == pytest.approx(0.05, rel=1e-9)
    assert res["metrics"]["uc_history_max_rel_error_t"] == t5
    assert not res["checks"]["uc_history_max_rel_error"]["pass"] and not res["pass"]


def test_case_output_schedule_has_no_early_acceleration(tmp_path):
    """TimeOut 0.02 s (the cases' schedule): the history from t = 0.02 s, the acceleration reported missing."""
    times = [0.0, 0.02, 0.04, 0.06, 0.5, 1.0000031]          # the last stamped a step after TimeMax
    res = compare(lapillonne_run(tmp_path / "run", times), "poiseuille")
    mt = res["metrics"]
    assert mt["uc_history_parts"] == 5 and mt["uc_history_t_last"] == 1.0000031
    assert mt["uc_history_max_rel_error"] < 1e-12                  # the same PCHIP of the data as the metric's
    assert "core_acceleration_rel_error" not in mt and "core_acceleration_sph" not in mt
    assert mt["core_acceleration_parts"] == 0
    assert "core_acceleration_rel_error" not in res["checks"]
    assert "early core acceleration not available" in res["notes"] and "--tout 0.001" in res["notes"]
    assert "first part in [0.01, 1] s is at t = 0.02" in res["notes"]
    json.loads(Path(res["files"]["errors"]).read_text())           # valid JSON (no NaN)


def test_plug_velocity_of_the_steady_profile(tmp_path):
    for factor, want in ((1.0, 0.0), (1.03, 0.03)):
        res = compare(lapillonne_run(tmp_path / f"run{factor}", [0.0, 1.0], factor=factor, steady=True),
                      "poiseuille")
        mt = res["metrics"]
        assert mt["plug_velocity_rel_error"] == pytest.approx(want, abs=1e-12)
        # the plug |z − c| < y0 = 2 dp: the rows 0, ±dp (±2 dp lies on the plug edge, in or out by round-off)
        assert mt["plug_velocity_particles"] in (12, 16, 20)
        assert mt["plug_velocity_centre_exact"] == pytest.approx(0.08 + 1e-4 / 10, rel=1e-9)
        assert abs(mt["plug_velocity_ref"] / mt["plug_velocity_centre_exact"] - 1) < 2e-4
        assert res["checks"]["plug_velocity_rel_error"]["pass"] is (want < 0.02)
        assert mt["rel_l2"] == pytest.approx(want, abs=1e-12)
    assert mt["plug_velocity_sph"] == pytest.approx(1.03 * mt["plug_velocity_ref"], rel=1e-12)


def test_history_column_selection(tmp_path):
    run = lapillonne_run(tmp_path / "run", [0.0, 0.02, 0.04])
    res = compare(run, "poiseuille", {"uc_history": "uc_hbp_m10_dsph50"})
    assert res["metrics"]["uc_history_column"] == "uc_hbp_m10_dsph50"
    # the DualSPHysics-convention history differs from the standard one by ~0.3 % at t = 0.02 s
    assert 1e-3 < res["metrics"]["uc_history_max_rel_error"] < 5e-3
    res = compare(run, "poiseuille", {"uc_history": "none"})
    assert "uc_history_max_rel_error" not in res["metrics"] and "history" not in res["files"]
    assert "uc_history_max_rel_error" not in res["checks"] and "plug_velocity_rel_error" not in res["checks"]
    with pytest.raises(NnsphError, match=r"uc_history='uc_hbp_m1O'.*did you mean 'uc_hbp_m10'"):
        compare(run, "poiseuille", {"uc_history": "uc_hbp_m1O"})
    # another yield stress: no reference history, no start-up metrics, no Lapillonne checks
    other = compare(lapillonne_run(tmp_path / "ty", [0.0, 0.02], tau_yield=2e-4), "poiseuille")
    assert "uc_history_column" not in other["metrics"] and "uc_history" not in other["parameters"]
    assert "plug_velocity_rel_error" in other["metrics"] and "plug_velocity_rel_error" not in other["checks"]


def test_startup_reference_matching():
    base = dict(visco=1e-6, tau_yield=1e-4, hbp_m=100.0, hbp_n=1.0, tau_max=0.0, eta_cap=1.0001e-2)
    ref, why = startup_reference(base, 1.0, 5e-4)
    assert ref["column"] == "uc_hbp_m100" and why == "" and ref["accel_theory"] == pytest.approx(0.8)
    neg, _ = startup_reference(base, -1.0, 5e-4)
    np.testing.assert_array_equal(neg["uc"], -ref["uc"])
    assert neg["accel_theory"] == pytest.approx(-0.8)
    newt, _ = startup_reference(dict(base, tau_yield=0.0, hbp_m=0.0, eta_cap=1e-6), 1.0, 5e-4)
    assert newt["column"] == "uc_newtonian_K" and newt["accel_theory"] == 1.0
    for change, needle in ((dict(hbp_m=50.0), "no column"), (dict(hbp_m=float("inf")), "no column"),
                           (dict(eta_cap=5e-3), "no column"),
                           (dict(visco=2e-6), "K/rho"), (dict(hbp_n=0.5), "n = 0.5")):
        none, why = startup_reference(dict(base, **change), 1.0, 5e-4)
        assert none is None and needle in why
    assert startup_reference(base, 1.0, 6e-4)[0] is None
    assert startup_reference(base, 2.0, 5e-4)[0] is None


def test_startup_metrics_windows():
    """Pure function: the window [0.01, 1] (with 1e-3 slack), at least two early parts, interpolation."""
    rt = np.array([0.0, 0.5, 2.0])
    ru = np.array([0.0, 1.0, 1.0])
    t = np.array([0.0, 0.00998, 0.0100001, 0.3, 1.0009, 1.5])
    uc = np.array([0.0, 9.0, 1.0, 1.0, 1.0, 9.0])
    mt, ref_at, notes = startup_metrics(t, uc, rt, ru, 0.8, accel_tmax=0.005)
    assert mt["uc_history_parts"] == 3 and mt["uc_history_t_first"] == 0.0100001
    assert mt["uc_history_t_last"] == 1.0009
    assert np.isfinite(ref_at).all() and ref_at[0] == 0.0
    assert "core_acceleration_sph" not in mt and any("not available" in n for n in notes)
    t = np.array([0.0, 0.001, 0.002])
    mt, _, _ = startup_metrics(t, 0.7 * t, np.array([0.0, 1.0]), np.array([0.0, 0.8]), 0.8)
    assert mt["core_acceleration_sph"] == pytest.approx(0.7) and mt["core_acceleration_ref"] == pytest.approx(0.8)
    assert mt["core_acceleration_rel_error"] == pytest.approx(0.125) and "uc_history_max_rel_error" not in mt


def test_two_centre_rows_are_averaged(tmp_path):
    """A lattice with no row on the centre line (2a/dp = 21): u_c = the mean of the rows at ±dp/2."""
    dp = 2 * A_HALF / 21
    times = [0.0, 0.02, 0.04]
    f = PchipInterpolator(HIST["t"], HIST["uc_hbp_m10"])
    rd = lapillonne_run(tmp_path / "run", times, dp=dp)
    # overwrite with an antisymmetric perturbation about the centre: the mean of the two rows cancels it
    for i, t in enumerate(times):
        snap = rd.read(i)
        arr = {k: np.array(v) for k, v in snap.arrays.items()}
        fl = arr["type"] == TYPE_FLUID
        arr["vel"][fl, 0] = f(t) * (1.0 + 50.0 * (arr["pos"][fl, 2] - A_HALF))
        write_snapshot(rd.parts[i], arr, snap.meta)
    res = compare(rd, "poiseuille")
    hist = load_reference_csv(res["files"]["history"])[1]
    assert np.all(hist["count"] == 8)                                  # two rows of 4
    assert res["metrics"]["uc_history_max_rel_error"] < 1e-12


def test_report_plots_the_history_and_run_compare_once(tmp_path):
    rd = lapillonne_run(tmp_path / "run", [0.0, 0.02, 0.04, 0.06])
    run_compare(rd, "poiseuille", parts="1:3")
    errors = json.loads((rd.path / "compare" / "errors.json").read_text())
    assert "uc_history_max_rel_error" in errors["metrics"] and len(errors["series"]) == 3
    assert not list((rd.path / "compare" / "parts").rglob("history_*.csv"))      # the history: the last only
    page = build_report(rd).read_text()
    assert 'alt="centre velocity history poiseuille"' in page and "uc_history_max_rel_error" in page
