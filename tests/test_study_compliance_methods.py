"""The compliance-methods study on a shortened scenario (the full one takes ~30 s)."""

import json

from studies import compliance_methods as cm


def test_compliance_study_runs_and_reports(tmp_path):
    sc = cm.Scenario(noisy_duration_s=100.0, noise_levels=(0.05,), sim_duration_s=20.0,
                     control_rate_comparison=False)
    cm.write(sc, tmp_path)
    s = json.loads((tmp_path / "summary.json").read_text())
    labels = [r["identification"] for r in s["rows"]]
    assert labels == ["noise-free, control rate (paper)", "5 % noise, multirate",
                      "5 % noise, multirate + PEM"]
    for row in s["rows"]:
        assert set(row["methods"]) == {k for k, _ in cm.METHODS}
    # Noise-free: the exact methods are 1e5 better than the ZOH fit (measured 9.8e-11 / 5.3e-5).
    free = s["rows"][0]["methods"]
    assert free["continuous"]["compliance_error"] < 1e-3 * free["zoh"]["compliance_error"]
    report = (tmp_path / "report.md").read_text()
    assert "fig_compliance_methods.png" in report
    assert (tmp_path / "fig_compliance_methods.png").exists()
