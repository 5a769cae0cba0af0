"""The tutorial (docs/tutorial.py, a jupytext percent script) runs as it is."""

import runpy
from pathlib import Path

TUTORIAL = Path(__file__).resolve().parent.parent / "docs" / "tutorial.py"


def test_tutorial_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("WORKBENCH_TUTORIAL_OUT", str(tmp_path))
    runpy.run_path(str(TUTORIAL), run_name="__main__")
    out = capsys.readouterr().out
    assert "certified=True" in out and "TrackingRun" in out
    assert (tmp_path / "tutorial_bode.png").stat().st_size > 10_000
