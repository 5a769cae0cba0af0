"""The H∞-bound study on the one-mass plant (--quick; the paper run takes minutes)."""

from studies import hinf_bound


def test_quick_study_meets_and_certifies_its_bound(tmp_path):
    assert hinf_bound.main(["--quick", "--out", str(tmp_path)]) == 0
    import json

    s = json.loads((tmp_path / "summary.json").read_text())
    free, *bounded = s["rows"]
    assert free["factor"] is None and free["hinf"] == s["gamma0"] and free["certified"]
    assert [r["factor"] for r in bounded] == list(hinf_bound.QUICK["factors"])
    for r in bounded:
        assert r["hinf"] <= r["hinf_bound"] * (1 + 1e-6) and r["certified"], r["label"]
        assert r["checks"]["hinf_bound"] is True and r["hinf_certificate"]["lmi_margin"] > 0
        assert r["h2"] >= free["h2"] * (1 - 1e-6)  # a constraint cannot lower the H2 cost
    for r in s["rows"]:  # each controller closed around the true plant, as feedback_design
        assert r["loop_stable"] and len(r["disturbance_position_exact"]) == 1
        assert 0 < r["tracking_rms_relative"][0] < 1 and r["step_within_s"] > 0
    text = (tmp_path / "report.md").read_text()
    assert "| bound 0.7 γ₀ |" in text and "every design is certified" in text
    assert (tmp_path / "fig_hinf.png").stat().st_size > 10_000
