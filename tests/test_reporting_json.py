"""A summary read back as it was written: its non-finite numbers floats again."""

import math

from workbench.reporting import read_json, write_json


def test_a_summary_reads_back_with_its_non_finite_numbers(tmp_path):
    data = {"ratio": [0.1, float("nan"), float("inf")], "low": -math.inf,
            "nested": {"status": "optimal", "x": [[1.0, float("nan")]]}, "n": 3}
    path = write_json(tmp_path / "s.json", data)
    back = read_json(path)
    assert back["n"] == 3 and back["ratio"][0] == 0.1 and back["nested"]["status"] == "optimal"
    assert math.isnan(back["ratio"][1]) and back["ratio"][2] == math.inf
    assert back["low"] == -math.inf and math.isnan(back["nested"]["x"][0][1])
    assert "nan" in path.read_text()  # stored as strings: JSON has no NaN
