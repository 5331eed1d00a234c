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


def _text(dom: str) -> str:
    """The visible text of a dumped DOM (tags, the script and the style removed)."""
    dom = re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.DOTALL)
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", dom))


def _all_loaded(dom: str) -> int:
    status = image_status(dom)
    assert status and status == ["yes"] * len(status), status
    return len(status)


def test_a_flight_with_no_truth_in_chromium(tmp_path: Path) -> None:
    run = write_sample_run(tmp_path / "real", duration=30.0, rate_hz=5.0, truth=False, flight_format="csv")
    html = write_report(run)
    dom = dump_dom(html, tmp_path / "profile")
    n = _all_loaded(dom)
    text = _text(dom)
    assert n >= 12, n
    # the title wording matches the data: vanes and probe, no truth
    assert "estimates with ± 2σ against vane" in text and "against vane and truth" not in text
    assert "Static temperature, static pressure, dynamic pressure and pressure altitude" in text
    assert "estimate minus vane with the Table 1 accuracy" in text
    assert "flight.csv" in text
    # the sample's NIS are consistent: the check is made and passes
    assert "consistency checks (NIS): 0 failed" in text


@pytest.mark.parametrize("noise_scale", [pytest.param(1.0, marks=pytest.mark.slow), 5.0])
def test_a_20_run_campaign_in_chromium(tmp_path: Path, noise_scale: float) -> None:
    from vairdata.report.campaign import write_campaign_report
    from vairdata.report.sample import write_sample_campaign

    camp = write_sample_campaign(tmp_path / "mc", runs=20, noise_scale=noise_scale)
    dom = dump_dom(write_campaign_report(camp), tmp_path / "profile")
    assert _all_loaded(dom) == 5
    text = _text(dom)
    for title in (
        "Each run's RMS error",
        "Each run's share within 2σ",
        "Error against Mach number, pooled over the runs",
        "Error against altitude, pooled over the runs",
        "NEES and NIS against time",
    ):
        assert title in text
    assert "synthetic failure of run 7" in text
    if noise_scale == 1.0:
        assert "Failed consistency checks" not in text and "2 failed" not in text
    else:
        assert "Failed consistency checks (2)" in text
        assert "nis_velocity: average NIS" in text and "times too small" in text
