"""The mutation study's own arithmetic and records (studies/mutation_testing.py).

Its score decides issue 15's verdict, so the parts that make the number are checked here without
running mutmut: the score over statuses, the Wilson interval against its closed form, the sample,
and the equivalences (a recorded equivalent mutant must still match a line of the sources: a
stale record would explain away nothing, or the wrong mutant).
"""

import math
import tomllib

import numpy as np
import pytest

from studies import mutation_testing as mt
from studies.paths import REPO_ROOT


def test_score_counts_equivalent_survivors_out_and_no_tests_against():
    statuses = {"a": "killed", "b": "survived", "c": "no tests", "d": "timeout",
                "e": "survived", "f": "caught by type check", "g": "segfault"}
    assert mt.score(statuses, equivalent={"e": "a reason"}) == (4, 6)
    assert mt.score(statuses, equivalent={}) == (4, 7)
    # an explanation of a killed mutant changes nothing
    assert mt.score(statuses, equivalent={"a": "a reason"}) == (4, 7)


@pytest.mark.parametrize("k, n", [(97, 111), (0, 10), (10, 10), (491, 574), (1, 2)])
def test_wilson_interval_is_the_closed_form(k, n):
    z = 1.959963984540054  # the 97.5 % normal quantile
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo, hi = mt.wilson_interval(k, n)
    assert lo == pytest.approx(max(0.0, centre - half), abs=1e-12)
    assert hi == pytest.approx(min(1.0, centre + half), abs=1e-12)
    assert mt.wilson_interval(0, 0) == (0.0, 1.0)


def test_the_sample_is_reproducible_uniform_and_without_repeats():
    names = [f"workbench.m.x_f__mutmut_{i}" for i in range(1000)]
    a = mt.sample_names(names, 120, seed=8)
    assert a == mt.sample_names(list(reversed(names)), 120, seed=8)  # order of input: none
    assert len(set(a)) == 120 and set(a) <= set(names)
    assert a != mt.sample_names(names, 120, seed=9)
    assert mt.sample_names(names[:5], 120, seed=8) == mt.sample_names(names[:5], 5, seed=8)
    # uniform: over 200 seeds every name is drawn about 24 times (binomial, 120/1000 each)
    counts = dict.fromkeys(names, 0)
    for seed in range(200):
        for name in mt.sample_names(names, 120, seed):
            counts[name] += 1
    assert 5 <= min(counts.values()) and max(counts.values()) <= 48


def _diff(before: str, after: str, indent: str = "    ") -> str:
    return (f"--- workbench/x.py\n+++ workbench/x.py\n@@ -1,3 +1,3 @@\n def f():\n"
            f"-{indent}{before}\n+{indent}{after}\n {indent}return x\n")


def test_an_equivalence_covers_exactly_its_own_change():
    (before, after), reason = next(iter(mt.EQUIVALENT_CHANGES.items()))
    assert mt.equivalence_reason(_diff(before, after)) == reason
    assert mt.equivalence_reason(_diff(before, after, indent="        ")) == reason
    assert mt.equivalence_reason(_diff(before, after + " ")) == reason  # stripped
    assert mt.equivalence_reason(_diff(before, after.replace("0", "7"))) is None
    assert mt.equivalence_reason(_diff(after, before)) is None  # the change has a direction
    two = _diff(before, after).replace(" def f():\n", "-    y = 1\n+    y = 2\n")
    assert mt.equivalence_reason(two) is None  # two changed lines: not this change


def test_the_float_conversion_rule_sees_only_a_dropped_conversion():
    rule = "drops a float64 conversion"
    got = mt.equivalence_reason(_diff("a = np.asarray(x, dtype=float)", "a = np.asarray(x, )"))
    assert got is not None and got.startswith(rule)
    got = mt.equivalence_reason(_diff("a = b.astype(float)", "a = b.astype(None)"))
    assert got is not None and got.startswith("numpy reads the dtype None as float64")
    # the numpy fact the rule rests on: a long-double array converts to the same float64 bytes
    x = np.arange(1, 4, dtype=np.longdouble) / 3
    assert x.astype(None).dtype == np.float64
    assert x.astype(None).tobytes() == x.astype(float).tobytes()
    got = mt.equivalence_reason(_diff("a = np.asarray(x, dtype=float)",
                                      "a = np.asarray(x, dtype=None)"))
    assert got is not None and got.startswith(rule)  # asarray(dtype=None) converts nothing
    assert mt.equivalence_reason(_diff("a = np.asarray(x, dtype=float)",
                                       "a = np.asarray(y, dtype=float)")) is None
    assert mt.equivalence_reason(_diff("a = np.asarray(x, dtype=int)",
                                       "a = np.asarray(x, )")) is None  # no float marker


def _source_lines() -> set[str]:
    config = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    return {line.strip() for module in config["only_mutate"]
            for line in (REPO_ROOT / module).read_text(encoding="utf-8").splitlines()}


def test_every_recorded_equivalence_is_a_line_of_the_sources_now():
    """A recorded equivalent change whose original line is gone (the code was rewritten) is
    stale: it must be removed, or it would explain a mutant of code that no longer exists."""
    lines = _source_lines()
    stale = [before for before, _ in mt.EQUIVALENT_CHANGES if before not in lines]
    assert not stale, stale
    for (before, after), reason in mt.EQUIVALENT_CHANGES.items():
        assert before != after and len(reason) > 40, before  # a change, and a reason in words


def test_every_module_the_study_mutates_exists_and_each_test_file_too():
    config = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    for path in config["only_mutate"] + config["pytest_add_cli_args_test_selection"]:
        assert (REPO_ROOT / path).is_file(), path
    assert mt.TARGET_SCORE == 0.90  # issue 15's figure


# -- placing mutants on source lines (studies/mutation_coverage.py) -----------------------------

SOURCE = '''\
import numpy as np


def f(x, scale=2.0):
    y = x * scale
    if y > 1:
        return y
    return -y


class K:
    def g(self, a):
        return a + 1
'''

GENERATED = '''\
def x_f__mutmut_orig(x, scale=2.0):
    y = x * scale
    if y > 1:
        return y
    return -y


def x_f__mutmut_1(x, scale=2.0):
    y = x / scale
    if y > 1:
        return y
    return -y


def x_f__mutmut_2(x, scale=2.0):
    y = x * scale
    if y > 1:
        return y
    return +y


def x_f__mutmut_3(x, scale=3.0):
    y = x * scale
    if y > 1:
        return y
    return -y


class K:
    def xǁKǁg__mutmut_orig(self, a):
        return a + 1

    def xǁKǁg__mutmut_1(self, a):
        return a - 1


def x_gone__mutmut_1(x):
    return x
'''


def test_each_mutant_is_placed_on_the_source_line_it_changes(tmp_path):
    from studies import mutation_coverage as mc

    (tmp_path / "src" / "pkg").mkdir(parents=True)
    (tmp_path / "mut" / "pkg").mkdir(parents=True)
    (tmp_path / "src" / "pkg" / "m.py").write_text(SOURCE)
    (tmp_path / "mut" / "pkg" / "m.py").write_text(GENERATED)
    lines = mc.mutant_lines(tmp_path / "mut", tmp_path / "src", ["pkg/m.py", "pkg/absent.py"])
    assert lines == {"pkg.m.x_f__mutmut_1": 5, "pkg.m.x_f__mutmut_2": 8,
                     "pkg.m.x_f__mutmut_3": 4,  # a default argument: the def line
                     "pkg.m.xǁKǁg__mutmut_1": 13, "pkg.m.x_gone__mutmut_1": None}
    # the lines are those of the source: the changed text is there
    src = SOURCE.splitlines()
    assert "x * scale" in src[5 - 1] and "return -y" in src[8 - 1] and "a + 1" in src[13 - 1]


def test_gaps_count_the_mutants_on_lines_no_test_executes():
    from studies import mutation_coverage as mc

    lines = {"pkg.m.x_f__mutmut_1": 5, "pkg.m.x_f__mutmut_2": 8, "pkg.m.x_f__mutmut_3": 4,
             "pkg.n.x_h__mutmut_1": 8, "pkg.m.x_gone__mutmut_1": None}
    gaps = mc.summarize_gaps({"pkg/m.py": [8, 9], "pkg/n.py": []}, lines,
                             sample=["pkg.m.x_f__mutmut_2", "pkg.m.x_f__mutmut_1"])
    assert gaps == {"statements_missed": 2, "mutants": 5, "unplaced": 1,
                    "mutants_on_missed_lines": 1,  # line 8 of m, not line 8 of n
                    "by_module": {"pkg/m.py": {"lines": [8, 9], "mutants": 1}},
                    "sampled_on_missed_lines": ["pkg.m.x_f__mutmut_2"]}
    text = mt.coverage_text(gaps)
    assert "2 statements of the mutated modules are executed by no test" in text
    assert "1 of the 5 mutants (20.0 %)" in text and "| `pkg/m.py` | 8, 9 | 1 |" in text
    assert mt.coverage_text(None).startswith("Not measured in this run")
