"""Size and load time of ``utpp report`` for a 20-run compare of PP and UTPP on curves.xodr.

Runs ``utpp compare examples/curves_utpp.toml --controllers pp,utpp`` (20 runs over the whole
1.15 km road) into a temporary folder, writes its ``report.html`` and opens it 5 times in
headless Chromium (``/usr/bin/chromium`` through playwright): the load time is from
navigation to the page's ``utppReport.ready`` (data parsed, road, replay, plots and tables
drawn), the median of the 5. The reference, timed in the same run: the same page with its
script replaced by one that only parses the inline data (``JSON.parse``), so the ratio is
what drawing the page costs on top of reading its data. Prints page size [MB], build time
[s], load time [s] and the ratio.
"""

from __future__ import annotations

import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

from utpp.sim.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
PARSE_ONLY = (
    "<script>window.utppReport = {ready: JSON.parse(document.getElementById('utpp-data')"
    ".textContent) !== null};</script>"
)


def _load_times(context, path: Path, count: int = 5) -> list[float]:
    times = []
    for _ in range(count):
        page = context.new_page()
        began = time.perf_counter()
        page.goto(path.as_uri(), wait_until="load")
        page.wait_for_function("window.utppReport && window.utppReport.ready", timeout=60_000)
        times.append(time.perf_counter() - began)
        page.close()
    return times


def main() -> int:
    from playwright.sync_api import sync_playwright

    from utpp.cli import main as utpp

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "compare"
        example = str(EXAMPLES / "curves_utpp.toml")
        code = utpp(["compare", example, "--controllers", "pp,utpp", "--quiet", "--out", str(out)])
        if code:
            return code
        from utpp.viz.report import write_report

        began = time.perf_counter()
        page = write_report(out)
        built = time.perf_counter() - began
        html = page.read_text(encoding="utf-8")
        script = re.compile(r"<script>\n.*?</script>", re.S)
        inert = Path(tmp) / "parse_only.html"
        inert.write_text(script.sub(lambda m: PARSE_ONLY, html, count=1), encoding="utf-8")
        with sync_playwright() as p:
            context = p.chromium.launch_persistent_context(
                str(Path(tmp) / "profile"),
                executable_path="/usr/bin/chromium",
                args=ARGS,
                headless=True,
                viewport={"width": 1200, "height": 900},
            )
            try:
                _load_times(context, page, 1)  # warm the browser's caches
                full = statistics.median(_load_times(context, page))
                parse = statistics.median(_load_times(context, inert))
            finally:
                context.close()
    size = len(html.encode("utf-8"))
    print(f"report.html: {size / 1e6:.2f} MB, built in {built:.2f} s")
    print(f"load in headless Chromium (median of 5): {full:.3f} s")
    print(f"reference (the same data, only JSON.parse): {parse:.3f} s; ratio {full / parse:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
