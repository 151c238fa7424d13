"""The report in a real browser: every figure loads, the console stays silent, a screenshot is kept.

Headless Chromium opens a page that frames ``report.html`` and reports, once the report has
loaded, how many images it holds and which failed to decode; Chromium's own log carries any
console message or uncaught error. `.ci/run` installs Debian's ``chromium``; where no Chromium
is found (a user's laptop) this module is skipped, saying why.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from fullfield.analysis.pipeline.cli import main as analyze_main
from tests.conftest import FAST_ANALYSIS

pytestmark = pytest.mark.slow

CHROMIUM = next((path for name in ("chromium", "chromium-browser", "google-chrome") if (path := shutil.which(name))),
                None)
if CHROMIUM is None:
    pytest.skip("no Chromium here (`apt-get install chromium`): the report is not checked in a browser",
                allow_module_level=True)

HARNESS = """<!DOCTYPE html><html><body><iframe id="report" src="{report}" width="1200" height="900"></iframe>
<pre id="result">pending</pre><script>
document.getElementById("report").addEventListener("load", function () {{
  var doc = this.contentDocument, images = Array.from(doc.images);
  var broken = images.filter(function (i) {{ return !(i.complete && i.naturalWidth > 0); }})
                     .map(function (i) {{ return i.alt; }});
  document.getElementById("result").textContent = JSON.stringify(
    {{images: images.length, broken: broken, title: doc.title, headings: doc.querySelectorAll("h2").length}});
}});
</script></body></html>"""


def _chromium(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--enable-logging=stderr", "--v=0", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def report(short_session, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browser") / "res"
    assert analyze_main([str(short_session), "--out", str(out), *FAST_ANALYSIS]) == 0
    return out / "report.html"


def test_every_figure_of_the_report_loads_and_the_console_is_silent(report, tmp_path):
    harness = tmp_path / "harness.html"
    harness.write_text(HARNESS.format(report=report.resolve().as_uri()))
    shown = _chromium("--allow-file-access-from-files", "--virtual-time-budget=10000", "--dump-dom",
                      harness.as_uri())
    found = re.search(r'<pre id="result">([^<]*)</pre>', shown.stdout)
    assert found, shown.stderr[-2000:]
    state = json.loads(found.group(1))
    figures = sorted(p.stem for p in (report.parent / "figures").glob("*.png"))
    assert state["images"] == len(figures) >= 8 and state["broken"] == [], state
    assert state["title"] == "fullfield report" and state["headings"] >= 3
    console = [line for line in shown.stderr.splitlines() if "CONSOLE" in line or "Uncaught" in line]
    assert console == [], console


def test_a_screenshot_of_the_report_is_kept(report):
    shot = report.parent / "report-screenshot.png"
    done = _chromium("--window-size=1200,4000", f"--screenshot={shot}", report.resolve().as_uri())
    assert done.returncode == 0, done.stderr[-2000:]
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 50_000
