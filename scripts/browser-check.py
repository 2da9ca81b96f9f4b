#!/usr/bin/env python3
"""Load Gauntlet's pages in headless Chromium and check that they render.

    python scripts/browser-check.py URL... --out DIR [--token T]
        [--expect-series JSON] [--chromium PATH]

For each URL (e.g. http://127.0.0.1:8080/ and
http://127.0.0.1:8080/v1/campaigns/ID/report, or a report file as
file:///path/report.html) this loads the page in headless Chromium through
Playwright and fails if:

- the page's own response is not a 2xx;
- anything reaches the console as an error: console.error, an uncaught
  exception, a resource that failed to load or answered 4xx/5xx (the
  pages name an inline icon, so not even /favicon.ico is asked for);
- an `<svg>` of a plot (`figure.plot svg`) has zero width or height on the
  page;
- a plot's `<g class="series">` groups are not as many as its
  `data-series` attribute says (the number of series the report's plot
  code drew), or a group that holds marks has no size;
- with --expect-series: the drawn series (groups holding at least one mark)
  are not the expected ones. JSON maps a figure kind (its `data-plot`) to
  the list of drawn-series counts of that kind's figures in page order,
  e.g. '{"ecdf": [1, 1], "dispersion-scatter": [2]}' (so [] says there is
  no plot of that kind). It applies to every page that has a plot; kinds
  not in the map are not checked.

It saves a full-page PNG screenshot of each page into DIR, writes DIR/
summary.json and prints the same JSON summary on stdout (per page: title,
links, and per plot its kind, size, data-series and per-series mark counts).
Exit status: 0 all checks passed, 1 a check failed (the failures on stderr
and in the summary), 2 the browser could not be started.

Chromium is Debian's (`apt-get install chromium`), at /usr/bin/chromium
unless --chromium or GAUNTLET_CHROMIUM says otherwise; Playwright for
Python (`pip install playwright`) drives it. `playwright install` is not
needed: no browser is downloaded.
"""

import argparse
import json
import os
import re
import shutil
import sys
import urllib.parse


# What the page reports about itself, computed in the browser after load.
# Sizes are CSS pixels from getBoundingClientRect (the laid-out size, which
# is what a reader sees; the SVG's width attribute alone would not show a
# plot collapsed by CSS).
MEASURE_JS = r"""
() => {
  const rect = (el) => {
    const r = el.getBoundingClientRect();
    return { width: r.width, height: r.height };
  };
  // The elements a series draws with (plotters' SVG backend uses these).
  const MARKS = ["circle", "ellipse", "line", "path", "polygon", "polyline", "rect", "text"];
  const figures = [...document.querySelectorAll("figure.plot")].map((fig) => {
    const svg = fig.querySelector("svg");
    const title = fig.querySelector("figcaption strong");
    const out = {
      kind: fig.getAttribute("data-plot"),
      title: title ? title.textContent : null,
      svg: svg ? rect(svg) : null,
      data_series: svg ? svg.getAttribute("data-series") : null,
      series: [],
    };
    if (!svg) return out;
    // Only the plot's own series groups, not groups nested inside them.
    for (const g of svg.querySelectorAll(":scope > g.series")) {
      const marks = {};
      let count = 0;
      for (const tag of MARKS) {
        const n = g.getElementsByTagName(tag).length;
        if (n > 0) marks[tag] = n;
        count += n;
      }
      out.series.push({ name: g.getAttribute("data-series"), marks: marks, count: count, ...rect(g) });
    }
    return out;
  });
  return {
    title: document.title,
    ready: document.readyState,
    body: rect(document.body),
    links: [...document.querySelectorAll("a[href]")].map((a) => a.getAttribute("href")),
    figures: figures,
  };
}
"""


def screenshot_name(index, url):
    """A file name for a page's screenshot: its position and its path."""
    path = urllib.parse.urlparse(url).path.strip("/")
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", path).strip("-") or "index"
    return f"{index:02d}-{slug[:80]}.png"


def check_page(page_info, expect):
    """The failures of one loaded page, as sentences."""
    failures = []
    if page_info["ready"] != "complete":
        failures.append(f"document.readyState is {page_info['ready']!r}, not 'complete'")
    if page_info["body"]["width"] <= 0 or page_info["body"]["height"] <= 0:
        failures.append(f"the body has no size: {page_info['body']}")
    drawn_by_kind = {}
    for k, fig in enumerate(page_info["figures"]):
        name = f"plot {k + 1} ({fig['kind']}: {fig['title']})"
        svg = fig["svg"]
        if svg is None:
            failures.append(f"{name} has no <svg>")
            continue
        if svg["width"] <= 0 or svg["height"] <= 0:
            failures.append(f"{name}: its <svg> is {svg['width']} x {svg['height']} px")
        try:
            declared = int(fig["data_series"])
        except (TypeError, ValueError):
            failures.append(f"{name}: data-series is {fig['data_series']!r}, not a number")
            declared = None
        groups = len(fig["series"])
        if declared is not None and groups != declared:
            failures.append(f"{name}: {groups} <g class=\"series\"> but data-series = {declared}")
        drawn = 0
        for s in fig["series"]:
            if s["count"] == 0:
                continue  # a series with nothing to draw, e.g. "failures (0)"
            drawn += 1
            # A single horizontal or vertical line has one zero extent, so
            # only both being zero means nothing visible was laid out.
            if s["width"] <= 0 and s["height"] <= 0:
                failures.append(f"{name}: series {s['name']!r} has {s['count']} marks but no size")
        fig["drawn"] = drawn
        drawn_by_kind.setdefault(fig["kind"], []).append(drawn)
    if expect is not None and page_info["figures"]:
        for kind in sorted(expect):
            want = expect[kind]
            got = drawn_by_kind.get(kind, [])
            if want != got:
                failures.append(
                    f"plots of kind {kind!r}: drawn series per plot {got}, expected {want}"
                )
    return failures


def main():
    parser = argparse.ArgumentParser(
        description="Load pages in headless Chromium; check console, plot sizes and series; screenshot them."
    )
    parser.add_argument("urls", nargs="+", metavar="URL")
    parser.add_argument("--out", required=True, help="directory for the screenshots and summary.json")
    parser.add_argument("--token", help="bearer token sent with every request (gauntlet serve --token)")
    parser.add_argument(
        "--expect-series",
        help='JSON: figure kind -> drawn-series count of each such plot, e.g. \'{"ecdf": [1, 1]}\'',
    )
    parser.add_argument(
        "--chromium",
        default=os.environ.get("GAUNTLET_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium",
        help="the Chromium binary (default: GAUNTLET_CHROMIUM, else chromium on PATH)",
    )
    parser.add_argument("--timeout-s", type=float, default=60.0, help="per page load (default 60)")
    args = parser.parse_args()

    expect = None
    if args.expect_series:
        expect = json.loads(args.expect_series)
        if not isinstance(expect, dict) or not all(
            isinstance(v, list) and all(isinstance(n, int) for n in v) for v in expect.values()
        ):
            sys.exit("--expect-series: a JSON object of lists of integers, e.g. '{\"ecdf\": [1, 1]}'")

    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError:
        print(
            f"{sys.executable} cannot import playwright: pip install playwright "
            "(scripts/test installs it into its venv); no `playwright install` is needed",
            file=sys.stderr,
        )
        return 2
    if not os.access(args.chromium, os.X_OK):
        print(
            f"no Chromium at {args.chromium}: apt-get install chromium (scripts/test does, as root), "
            "or give --chromium / GAUNTLET_CHROMIUM",
            file=sys.stderr,
        )
        return 2

    os.makedirs(args.out, exist_ok=True)
    summary = {"chromium": args.chromium, "pages": [], "ok": True}
    with sync_playwright() as pw:
        try:
            # --no-sandbox: CI runs as root, where Chromium's sandbox refuses
            # to start. Playwright's own headless flag is kept off so that
            # --headless=new (the only headless mode of current Chromium) is
            # the one given.
            browser = pw.chromium.launch(
                executable_path=args.chromium,
                headless=False,
                args=["--headless=new", "--no-sandbox", "--disable-gpu"],
            )
        except PlaywrightError as e:
            print(f"cannot start {args.chromium}: {e}", file=sys.stderr)
            return 2
        summary["browser_version"] = browser.version
        headers = {"Authorization": f"Bearer {args.token}"} if args.token else {}
        context = browser.new_context(viewport={"width": 1400, "height": 900}, extra_http_headers=headers)
        for index, url in enumerate(args.urls, start=1):
            page = context.new_page()
            errors = []

            def on_console(message, errors=errors):
                if message.type != "error":
                    return
                errors.append(f"console.{message.type}: {message.text}")

            # Every way a page tells of a problem: console.error (Chromium
            # also logs failed loads there), uncaught exceptions, requests
            # that failed outright, and responses with an error status.
            page.on("console", on_console)
            page.on("pageerror", lambda e: errors.append(f"uncaught exception: {e}"))
            page.on(
                "requestfailed",
                lambda r: errors.append(f"request failed: {r.url}: {r.failure}"),
            )
            page.on(
                "response",
                lambda r: errors.append(f"HTTP {r.status}: {r.url}") if r.status >= 400 else None,
            )
            info = {"url": url}
            failures = []
            try:
                response = page.goto(url, wait_until="load", timeout=args.timeout_s * 1000)
                status = response.status if response is not None else None
                info["status"] = status
                if status is None or not 200 <= status < 300:
                    failures.append(f"the page answered {status}")
                measured = page.evaluate(MEASURE_JS)
                info.update(measured)
                failures += check_page(info, expect)
                shot = os.path.join(args.out, screenshot_name(index, url))
                page.screenshot(path=shot, full_page=True)
                info["screenshot"] = os.path.abspath(shot)
            except PlaywrightError as e:
                failures.append(f"loading the page: {e}")
            # Errors logged while the page was measured and shot count too.
            failures += errors
            info["console_errors"] = errors
            info["failures"] = failures
            info["ok"] = not failures
            summary["ok"] = summary["ok"] and info["ok"]
            summary["pages"].append(info)
            page.close()
        browser.close()

    text = json.dumps(summary, indent=2)
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        f.write(text + "\n")
    print(text)
    for info in summary["pages"]:
        for failure in info["failures"]:
            print(f"{info['url']}: {failure}", file=sys.stderr)
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
