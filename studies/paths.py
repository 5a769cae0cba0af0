"""Paths shared by the study scripts."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
REPORTS = REPO_ROOT / "reports"


def report_dir(name: str) -> Path:
    """The output folder of a study (``reports/<name>/``), created if needed."""
    path = REPORTS / name
    path.mkdir(parents=True, exist_ok=True)
    return path
