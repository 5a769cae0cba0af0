"""The README's interactive examples are doctests: run here, in order, in one namespace, so
that a changed repr, default or number makes this test fail instead of the README going stale.

Timings and residuals that vary between machines are elided with ``...`` in the README.
"""

import doctest
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

README = Path(__file__).resolve().parent.parent / "README.md"


def _examples() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    return "\n".join(b for b in blocks if b.lstrip().startswith(">>>"))


def test_readme_has_examples():
    assert _examples().count(">>>") >= 20


def test_readme_examples_run_as_written():
    parser = doctest.DocTestParser()
    test = parser.get_doctest(_examples(), {}, "README.md", str(README), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    failures = []
    runner.run(test, out=failures.append)
    assert runner.failures == 0, "".join(failures)
