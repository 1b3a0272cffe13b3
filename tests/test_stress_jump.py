"""Interface shear stress of ``nnpost compare --analytic layers`` (postprocess/benchmarks/layers.py,
:func:`interface_stress_metrics`; the two-layer row of docs/references.md: "stress jump / τ_interface"), on synthetic
two-layer channels whose velocity is the exact profile or a profile with a known stress error."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from postprocess import analytic as A
from postprocess import validate as V
from postprocess.compare import compare
from rundir_factory import make_channel_run

DP, H, GX = 0.05, 1.0, 0.1                 # the factory's channel: walls (innermost boundary rows) at -dp/2, H+dp/2
RHO, NU = (1200.0, 1000.0), (0.05, 0.005)  # kinematic viscosities: μ 60 and 5 Pa·s, ratio 12
LO, HI, Y_I = -0.5 * DP, H + 0.5 * DP, 0.5 * H


def exact_channel():
    laws = [A.Law.newtonian(r * n) for r, n in zip(RHO, NU)]
    return A.LayeredChannel([LO, Y_I, HI], laws, [r * GX for r in RHO])


def two_layer_run(path, upper_stress_error=0.0):
    """A steady two-layer run; ``upper_stress_error`` adds the parabola ε(z − y_i)(HI − z) to the upper layer,
    which changes μ₂ du/dz at the interface by that fraction of τ_i (and leaves u continuous and 0 at the wall)."""
    ch = exact_channel()
    tau_i = float(ch.stress(np.array([Y_I]))[0])
    eps = upper_stress_error * tau_i / (RHO[1] * NU[1] * (HI - Y_I))

    def velocity(z, t):
        z = np.asarray(z, dtype=float)
        return ch.velocity(z) + np.where(z > Y_I, eps * (z - Y_I) * (HI - z), 0.0)

    make_channel_run(path, nparts=2, dp=DP, H=H, velocity=velocity, excluded=False, rho_phase=RHO, nu_phase=NU,
                     tauy_phase=(0.0, 0.0))
    return tau_i


def test_exact_profile_has_no_stress_jump(tmp_path):
    tau_i = two_layer_run(tmp_path / "run")
    r = compare(tmp_path / "run", "layers")
    m = r["metrics"]["interface_0"]
    assert m["position"] == pytest.approx(Y_I)
    assert m["stress_exact"] == pytest.approx(tau_i, rel=1e-9)
    # the exact stress: ρ-weighted force balance, τ(y_i) = τ_wall − f₁ (y_i − LO); continuous
    assert m["stress_low"] == pytest.approx(tau_i, rel=1e-8) and m["stress_high"] == pytest.approx(tau_i, rel=1e-8)
    assert m["stress_jump_rel"] < 1e-8 and abs(m["stress_rel_error"]) < 1e-8
    assert m["stress_fit_bins"] == [10, 10]                    # default: every bin of each layer
    # the viscosity ratio shows in the one-sided shear rates
    assert m["shear_rate_high"] / m["shear_rate_low"] == pytest.approx(RHO[0] * NU[0] / (RHO[1] * NU[1]), rel=1e-7)
    assert r["checks"]["interface_0_stress_jump_rel"]["pass"]


@pytest.mark.parametrize("err", [0.2, -0.05])
def test_stress_error_on_one_side(tmp_path, err):
    two_layer_run(tmp_path / "run", upper_stress_error=err)
    r = compare(tmp_path / "run", "layers", {"stress_fit": 3})
    m = r["metrics"]["interface_0"]
    assert m["stress_high_rel_error"] == pytest.approx(err, abs=1e-7)
    assert abs(m["stress_low_rel_error"]) < 1e-8
    assert m["stress_jump_rel"] == pytest.approx(abs(err), abs=1e-7)
    assert m["stress_rel_error"] == pytest.approx(err, abs=1e-7)
    assert m["stress_jump_rel_ref_bins"] < 1e-8
    assert m["stress_fit_bins"] == [3, 3]
    assert r["checks"]["interface_0_stress_jump_rel"]["pass"] is (abs(err) <= 0.10)


def test_validate_rows_of_the_two_layer_case(tmp_path):
    """cases/CaseTwoLayerPoiseuille/validate.json reads the stress rows from errors.json."""
    two_layer_run(tmp_path / "out" / "Run", upper_stress_error=0.2)
    compare(tmp_path / "out" / "Run", "layers")
    cfg = V.load_config("CaseTwoLayerPoiseuille", Path(__file__).resolve().parent.parent / "cases")
    keys = [m["key"] for m in cfg["metrics"]]
    assert "interface_0.stress_jump_rel" in keys and "interface_0.stress_rel_error" in keys
    vals = V.measure("Run", cfg, tmp_path / "out")
    assert vals[("interface_0.stress_jump_rel", None)] == pytest.approx(0.2, abs=1e-7)
    row = next(m for m in cfg["metrics"] if m["key"] == "interface_0.stress_jump_rel")
    assert V._status(vals[("interface_0.stress_jump_rel", None)], row)[0] == "FAIL"
    saved = json.loads((tmp_path / "out" / "Run" / "compare" / "errors.json").read_text())
    assert saved["metrics"]["interface_0"]["stress_jump_rel"] == pytest.approx(0.2, abs=1e-7)
