"""The report in a real browser: headless Chromium loads every figure of the HTML.

Chromium dumps the DOM after the page's load event; the report's inline script has marked
every ``<img>`` with ``data-loaded="yes"`` or ``"no"`` (``complete && naturalWidth > 0``).
Skipped, with the reason, where Debian's ``chromium`` is not installed
(``scripts/install-chromium.sh`` installs it; ``.ci/run`` calls that).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from vairdata.report import write_report
from vairdata.report.sample import write_sample_run

pytestmark = pytest.mark.browser

CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser")
IMG_TAG = re.compile(r"<img\b[^>]*>")


def _chromium() -> str:
    for candidate in CANDIDATES:
        found = shutil.which(candidate)
        if found:
            return found
    pytest.skip("headless Chromium not installed (/usr/bin/chromium absent; run scripts/install-chromium.sh)")


def dump_dom(html_path: Path, profile_dir: Path) -> str:
    """The DOM of ``html_path`` after load, as headless Chromium serializes it."""
    command = [
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        f"--user-data-dir={profile_dir}",
        "--virtual-time-budget=10000",
        "--dump-dom",
        html_path.resolve().as_uri(),
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, f"chromium failed ({result.returncode}): {result.stderr[-2000:]}"
    return result.stdout


def image_status(dom: str) -> list[str]:
    """``data-loaded`` of every ``<img>`` in the dumped DOM (``"missing"`` if the script did not run)."""
    out = []
    for tag in IMG_TAG.findall(dom):
        match = re.search(r'data-loaded="(\w+)"', tag)
        out.append(match.group(1) if match else "missing")
    return out


@pytest.fixture(scope="module")
def report_html(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("browser-run")
    write_sample_run(run_dir, duration=30.0, rate_hz=4.0)
    return write_report(run_dir)


def test_every_figure_loads_in_chromium(report_html: Path, tmp_path: Path) -> None:
    n_img = len(IMG_TAG.findall(report_html.read_text(encoding="utf-8")))
    assert n_img >= 10
    dom = dump_dom(report_html, tmp_path / "profile")
    status = image_status(dom)
    assert len(status) == n_img
    assert status == ["yes"] * n_img, status
    widths = [int(w) for w in re.findall(r'data-natural-width="(\d+)"', dom)]
    assert len(widths) == n_img and min(widths) > 0
    assert f'data-ok="{n_img}"' in dom and f'data-total="{n_img}"' in dom


def test_the_check_catches_a_broken_figure(report_html: Path, tmp_path: Path) -> None:
    # the same page with the second figure's PNG corrupted: the check must report it
    html = report_html.read_text(encoding="utf-8")
    sources = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    broken = html.replace(sources[1], "iVBORw0KGgoAAAANSUhEUgAAAAEAAAAB" + "A" * 40, 1)
    page = tmp_path / "broken.html"
    page.write_text(broken, encoding="utf-8")
    status = image_status(dump_dom(page, tmp_path / "profile"))
    assert status[1] == "no"
    assert status.count("yes") == len(status) - 1


def test_skips_with_the_reason_when_chromium_is_absent(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(shutil, "which", lambda _name: None)
    with pytest.raises(pytest.skip.Exception, match="Chromium not installed"):
        _chromium()
