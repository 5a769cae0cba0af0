"""Paths shared by the study scripts."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
REPORTS = REPO_ROOT / "reports"


def report_dir(name: str) -> Path:
    """The output folder of a study (``reports/<name>/``), created if needed."""
    path = REPORTS / name
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_outputs(out: Path, summary: dict, report: str) -> None:
    """Write a study's ``summary.json``, ``report.md`` and the self-contained ``report.html``."""
    from workbench.reporting import write_html_report, write_json, write_text

    write_json(out / "summary.json", summary)
    write_text(out / "report.md", report)
    write_html_report(out / "report.md")
