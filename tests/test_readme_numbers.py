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
