"""The implementation study runs end to end (quick mode) and its table says what the
realization module measures."""

import json
import shutil

import pytest

from studies import implementation


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("implementation")
    assert implementation.main(["--out", str(out), "--quick"]) == 0
    s = json.loads((out / "summary.json").read_text())
    s["report"] = (out / "report.md").read_text()
    return s


def test_float32_shift_form_unstable_delta_form_stable(summary):
    forms = summary["designs"]["paper"]["forms"]
    assert forms["as-designed"]["float32"]["radius"] > 1  # issue 14: 1 + 9.3e-9
    assert forms["delta"]["float32"]["radius"] < 1
    assert "error" in forms["balanced"]  # the paper LQG controller is not minimal
    assert "unstable" in summary["report"]


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")
def test_compiled_step_agrees_and_is_timed(summary):
    for key, ag in summary["c_agreement"].items():
        assert ag["max_abs_difference"] == 0.0, key
        assert summary["c_timing"][key]["step_ns"] > 0


def test_observer_delta_form_meets_the_float32_bound_in_the_quick_run(summary):
    # quick mode: 20 s instead of one hour; the full study measures the hour
    lr = summary["long_runs"]
    assert lr["observer-delta/float32"]["rms_difference_points"] <= \
        implementation.TRACKING_TOLERANCE_POINTS
    assert lr["delta/float32"]["rms_difference_points"] > \
        implementation.TRACKING_TOLERANCE_POINTS
    assert "Meeting the bound: observer-delta" in summary["report"]
    # the observer forms are refused for the LMI design (no K, L), available for the LQGs
    assert "error" not in summary["designs"]["paper"]["forms"]["observer-delta"]
