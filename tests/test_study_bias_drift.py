"""The drift study's conclusions hold on its own numbers (12 s run)."""

import json

import pytest

from studies import bias_drift


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("bias_drift")
    assert bias_drift.main(["--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_paper_design_is_immune_to_drift(summary):
    errs = [max(r["paper"]["steady_rms_relative"]) for r in summary["ramp"]]
    assert max(errs) - min(errs) < 1e-6  # it does not feed back the accelerometers
    assert summary["doubling_rate"]["paper"] is None


def test_feedback_design_degrades_with_drift(summary):
    rate = summary["doubling_rate"]["feedback"]
    assert rate is not None and 1e-2 < rate < 1.0  # measured 0.22 m/s² per s
    assert summary["step"]["feedback"]["peak_m"] > 1e3 * summary["step"]["paper"]["peak_m"]
