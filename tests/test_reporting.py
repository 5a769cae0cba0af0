"""Report writing: deterministic figures, atomic writes, JSON conversion."""

import hashlib
import json
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from workbench import reporting


def _figure():
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot(np.linspace(0, 1, 50), np.sin(np.linspace(0, 6, 50)))
    ax.set_title("determinism")
    return fig


def test_figures_are_byte_identical_across_saves(tmp_path):
    a = reporting.save_figure(_figure(), tmp_path / "a.png")
    b = reporting.save_figure(_figure(), tmp_path / "b.png")
    assert a.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()


def test_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    reporting.write_json(target, {"x": 1})

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        reporting.write_json(target, {"x": 2})
    assert json.loads(target.read_text()) == {"x": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary left behind


def test_to_jsonable_converts_numpy_and_complex():
    data = {"a": np.float64(1.5), "b": np.arange(3), "c": 1 + 2j, "d": (np.int64(4), float("nan")),
            1: np.bool_(True)}
    out = reporting.to_jsonable(data)
    assert out == {"a": 1.5, "b": [0, 1, 2], "c": {"re": 1.0, "im": 2.0}, "d": [4, "nan"],
                   "1": True}
    json.dumps(out)  # must be serializable as is


def test_write_json_sorts_keys(tmp_path):
    path = reporting.write_json(tmp_path / "s.json", {"b": 1, "a": 2})
    assert path.read_text().index('"a"') < path.read_text().index('"b"')


@pytest.mark.parametrize("x, text", [
    (1.23456e-5, "1.23e-05"), (0.0123456, "0.0123"), (12.3456, "12.3"), (0.0, "0.0"),
    (123456.0, "1.23e+05"), (float("inf"), "inf"),
])
def test_fmt(x, text):
    assert reporting.fmt(x) == text


def test_markdown_table():
    assert reporting.markdown_table(["a", "b"], [[1, 2]]) == "| a | b |\n|---|---|\n| 1 | 2 |"
    # A magnitude |G| in a cell must not split the cell.
    assert reporting.markdown_table(["|G|"], [["x"]]).splitlines()[0] == "| \\|G\\| |"


def test_environment_lists_the_dependencies():
    env = reporting.environment()
    assert set(reporting._PACKAGES) <= set(env["packages"])
    assert env["packages"]["numpy"] == np.__version__
    import re
    import subprocess

    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                          cwd=Path(reporting.__file__).parent)
    if head.returncode == 0:  # a checkout: the commit, marked when the sources differ from it
        assert re.fullmatch(head.stdout.strip() + r"(\+changes)?", env["source"])
    else:
        assert env["source"] in ("not a git checkout", "unknown (git not available)")


def test_killed_writer_leaves_the_previous_report(tmp_path):
    # A real kill (SIGKILL) in the middle of a report write: the child stops after writing the
    # temporary file and before the rename; the report on disk is the previous one, whole.
    import signal
    import subprocess
    import sys
    import time

    target = tmp_path / "report.md"
    target.write_text("previous report\n")
    child = subprocess.Popen([sys.executable, "-c", (
        "import os, time\n"
        "from workbench import reporting\n"
        "os.replace = lambda *a: time.sleep(60)\n"
        f"reporting.write_text({str(target)!r}, 'new report' * 100000)\n")])
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".report.md.*.tmp")):
        time.sleep(0.05)
    assert list(tmp_path.glob(".report.md.*.tmp")), "the child never started writing"
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    assert target.read_text() == "previous report\n"
