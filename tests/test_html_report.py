"""The self-contained HTML report renders in headless Chromium with every figure loaded."""

import re
import shutil
import subprocess

import matplotlib.pyplot as plt
import numpy as np
import pytest

from workbench import reporting

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _report(tmp_path):
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot(np.arange(10), np.arange(10) ** 2)
    reporting.save_figure(fig, tmp_path / "fig_a.png")
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot(np.arange(10), -np.arange(10))
    reporting.save_figure(fig, tmp_path / "fig_b.png")
    md = tmp_path / "report.md"
    md.write_text("# A report\n\n" + reporting.markdown_table(["x", "|G(1)|"], [[1, 2]])
                  + "\n\n![a](fig_a.png)\n\n*caption a*\n\n![b](fig_b.png)\n")
    return reporting.write_html_report(md)


def test_html_is_self_contained(tmp_path):
    html = _report(tmp_path).read_text()
    assert html.count("data:image/png;base64,") == 2
    assert "fig_a.png" not in html  # embedded, not linked
    assert "<table>" in html and "|G(1)|" in html  # the escaped pipe stays inside its cell


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian package "
                    "'chromium'; .ci/run installs it)")
def test_html_renders_in_chromium_with_every_image(tmp_path):
    path = _report(tmp_path)
    profile = tmp_path / "profile"
    out = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={profile}", "--virtual-time-budget=5000",
         "--dump-dom", path.as_uri()],
        capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    body = re.search(r"<body[^>]*>", out.stdout)
    assert body is not None, out.stdout[:500]
    assert 'data-images="2"' in body.group(0)
    assert 'data-images-loaded="true"' in body.group(0)
