"""The dam-break metrics of nnpost validate (postprocess/benchmarks/dambreak.py::dambreak_front_errors) on synthetic fronts
built from the Koshizuka & Oka (1996) data themselves: exact data give zero errors, a pure time shift is detected as
a lead time and removed by the release correction, a uniformly faster front shows up as a speed error."""

import math

import numpy as np
import pytest

from postprocess.benchmarks.dambreak import FRONT_SPEED_T0, RELEASE_DELAY_T, dambreak_front_errors, koshizuka_oka_data


def _data_front(shift=0.0, scale=1.0):
    """The data's front as a dense time series, advanced by ``shift`` seconds and stretched by ``scale`` about
    x = L (linear between the points; x = L at t ≤ 0)."""
    td, xd = koshizuka_oka_data()
    t = np.linspace(0.0, 0.75, 751)
    x = np.interp(t + shift, np.r_[0.0, td], np.r_[1.0, xd])
    return t, 1.0 + scale * (x - 1.0)


def test_the_data_against_themselves():
    td, xd = koshizuka_oka_data()
    m = dambreak_front_errors(np.r_[0.0, td], np.r_[1.0, xd])
    assert m["front_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["front_speed_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["front_lead_time"] == pytest.approx(0.0, abs=1e-12)
    assert m["below_ritter"] and m["points"] == 13          # t ≤ 0.70 s


def test_a_time_shifted_front_is_a_lead_time_and_the_release_correction_removes_it():
    delay = RELEASE_DELAY_T / math.sqrt(2 * 9.81)
    m = dambreak_front_errors(*_data_front(shift=delay))
    assert m["release_delay"] == pytest.approx(0.0395, abs=1e-4)
    assert m["front_error"] > 0.05                       # a 0.04 s lead is a large raw error
    assert m["front_error_release_corrected"] < 1e-3     # linear interpolation of the data only
    # the data's own speed is not quite constant after 0.26 s: shifting it changes the fitted slope by 3.6 %
    assert m["front_speed_error"] == pytest.approx(0.0, abs=0.05)
    assert m["front_lead_time"] == pytest.approx(delay, rel=0.15)


def test_a_faster_front_is_a_speed_error():
    m = dambreak_front_errors(*_data_front(scale=1.1))
    assert m["front_speed_error"] == pytest.approx(0.1, abs=2e-3)
    td, _ = koshizuka_oka_data()
    assert (td >= FRONT_SPEED_T0).sum() >= 10


def test_above_ritter_is_flagged_and_a_short_run_refused():
    t = np.linspace(0.0, 0.5, 51)
    m = dambreak_front_errors(t, 1.0 + 2.0 * math.sqrt(2 * 9.81) * t * 1.01)
    assert not m["below_ritter"]
    from nnsph.errors import NnsphError
    with pytest.raises(NnsphError, match="before the first data point"):
        dambreak_front_errors([0.0, 0.05], [1.0, 1.05])
