"""Numbers the README quotes from the paper study are the ones its summary.json holds."""

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())  # lines joined
SUMMARY = json.loads((ROOT / "reports" / "paper_two_mass" / "summary.json").read_text())


def _sci(x: float, digits: int = 1) -> str:
    """1.7903e-12 -> '1.8e-12', as the README writes it."""
    mant, exp = f"{x:.{digits}e}".split("e")
    return f"{mant}e{int(exp)}"


@pytest.mark.parametrize("path, text", [
    (("identification", "markov_rel_error"), "Markov-parameter error {}"),
    (("identification", "bias_error_max_abs"), "bias error {} m/s²"),
    (("identification", "pole_error_rad_s"), "pole error {} rad/s"),
])
def test_identification_numbers(path, text):
    value = SUMMARY
    for key in path:
        value = value[key]
    assert text.format(_sci(value)) in README, (path, _sci(value))


def test_the_open_loop_finding_quotes_the_summary():
    con = SUMMARY["variants"]["consistent"]
    assert f"largest entry {_sci(con['L_plant_block_max_abs'])}" in README
    assert f"|G_c,y| = {_sci(con['controller_gain_acc_max'])} (40 digits)" in README
    assert f"|G_c,r| = {con['controller_gain_r_max']:.1f}" in README


BENCH = json.loads((ROOT / "reports" / "identification_benchmark" / "summary.json").read_text())


def test_the_benchmark_sentence_quotes_its_summary():
    cases = {c["case"]: c["tools"] for c in BENCH["cases"]}
    free, noisy = cases["control rate, noise-free, 20 s"], cases["control rate, 1 % noise, 60 s"]
    held_free = cases["multirate (hold 100), noise-free, 300 s"]
    held_noisy = cases["multirate (hold 100), 5 % noise, 300 s"]
    assert (f"pole errors {_sci(free['workbench']['pole_error_rad_s'])} and "
            f"{_sci(held_free['workbench']['pole_error_rad_s'])} rad/s") in README

    def best_peer(tools):
        return min(t["pole_error_rad_s"] for k, t in tools.items()
                   if not k.startswith("workbench") and "pole_error_rad_s" in t)

    assert (f"against {_sci(best_peer(free))} and {_sci(best_peer(held_free))} for the best "
            "peer") in README
    assert (f"errors are {_sci(held_noisy['workbench']['markov_rel_error'], 2)} and "
            f"{_sci(held_noisy['ctrlsys']['markov_rel_error'], 2)}") in README
    wd, cd = noisy["workbench_dec"], noisy["ctrlsys_dec"]
    assert f"({_sci(cd['pole_error_rad_s'])} against {_sci(wd['pole_error_rad_s'])} rad/s)" \
        in README
    assert f"({_sci(wd['markov_rel_error'])} against {_sci(cd['markov_rel_error'])})" in README
    assert f"bias ({_sci(wd['bias_error'])} against {cd['bias_error']:.2f} m/s²)" in README


def test_the_bias_limit_sentence_quotes_its_summary():
    from studies.bias_limit import best_at, settled

    lim = json.loads((ROOT / "reports" / "bias_limit" / "summary.json").read_text())
    row, k = best_at(lim, 30.0)
    assert f"from 30 s is {1 / row['ratio'][k]:.2f}× (issue 13 asks 10×" in README
    assert f"on {row['n_basis']} Laguerre functions" in README
    longest = [float(r["ratio"][r["settle_s"].index(120.0)]) for r in lim["frontiers"]
               if 120.0 in r["settle_s"] and settled(lim, r, r["settle_s"].index(120.0))]
    assert f"{1 / min(longest):.2f}× with 120 s of settling" in README


def test_the_proved_bias_limit_sentence_quotes_its_summary():
    from studies.bias_limit import best_at, bound_at

    lim = json.loads((ROOT / "reports" / "bias_limit" / "summary.json").read_text())
    proved = bound_at(lim, 30.0)
    assert proved > 0.1  # the README says 10× with 30 s is impossible
    lb = lim["lower_bound"]
    m1 = lb["ratio_lower"][lb["settle_s"].index(30.0)][0]
    assert f"leaves m1 at least {m1:.4f} of its open-loop RMS: at most {1 / proved:.2f}×" in README
    row, k = best_at(lim, 30.0)
    gap = 100 * (row["ratio"][k] / proved - 1)
    assert f"{1 / row['ratio'][k]:.2f}×, is within {gap:.0f} % of the bound" in README
    at = sorted((r["n_basis"], float(r["ratio"][r["settle_s"].index(30.0)]))
                for r in lim["frontiers"] if 30.0 in r["settle_s"])
    assert (f"({', '.join(str(n) for n, _ in at)} functions: "
            + ", ".join(f"{1 / x:.2f}×" for _, x in at) + ")") in README
    rej = [x["rejection"] for x in lim["feedback_design"]]
    assert f"reach {min(rej):.2f}× to {max(rej):.2f}×" in README
    cr = lb["crossing"]
    assert f"between {cr['excluded_up_to_s']:.3f} and {cr['not_excluded_from_s']:.3f} s" in README
