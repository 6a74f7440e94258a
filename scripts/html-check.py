#!/usr/bin/env python3
"""Open a fit's HTML report in a real headless browser, as a reviewer does, and
check what it shows.

    python3 scripts/html-check.py [--out DIR] [--report FILE.html]

1. Installs what is missing: Debian's Chromium (`apt-get install chromium`) and
   Playwright for Python (`pip install playwright==1.64.1`), which drives the
   system's browser (no browser download).
2. Writes the fit of the shipped sample record with the tool itself (`cargo
   run`, the build the tests left) into a temporary folder, unless --report
   names a page to open.
3. Opens its `report.html` alone, from the file, in headless Chromium, and
   checks that every plot (an inline SVG in a figure) is drawn with a nonzero
   size, that the coefficient table is there (a table naming
   `tail_rotor.T4`), that the page logged no error, raised no exception and
   asked for nothing beyond its own file; saves a full-page screenshot to DIR
   (default reports/html-check/).

Exits 0 when every check holds, 1 when one fails (each failure named), 2 when
the check cannot run.  CI (`.ci/run`) runs it.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLAYWRIGHT_VERSION = "1.64.1"
SAMPLE = os.path.join(ROOT, "flightdata", "sample-flight.mcap")
CHROMIUM = "/usr/bin/chromium"


def say(msg):
    print(f"html-check: {msg}", flush=True)


def fail_setup(msg):
    say(f"cannot run: {msg}")
    sys.exit(2)


def ensure_chromium():
    """Debian's Chromium, installed with apt if missing."""
    if os.path.exists(CHROMIUM):
        return
    if shutil.which("apt-get") is None:
        fail_setup(f"no {CHROMIUM} and no apt-get to install chromium")
    say("installing chromium")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env)
    subprocess.run(
        ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"],
        check=True,
        env=env,
        stdout=subprocess.DEVNULL,
    )
    if not os.path.exists(CHROMIUM):
        fail_setup(f"apt-get installed chromium, but there is no {CHROMIUM}")


def ensure_playwright():
    """Playwright for Python at the pinned version, installed with pip if missing."""
    try:
        from importlib.metadata import version

        if version("playwright") == PLAYWRIGHT_VERSION:
            return
    except Exception:
        pass
    say(f"installing playwright=={PLAYWRIGHT_VERSION}")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", f"playwright=={PLAYWRIGHT_VERSION}"], check=True)


def tool(*args, cwd):
    """Run uh1h-fit through cargo (the build the tests left, no rebuild)."""
    cmd = ["cargo", "run", "--quiet", "--manifest-path", os.path.join(ROOT, "Cargo.toml"), "--", *args]
    r = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        fail_setup(f"uh1h-fit {' '.join(args)} failed:\n{r.stderr}")


def check_page(path, png):
    """The failures of the page at `path`; its screenshot saved to `png`."""
    from playwright.sync_api import sync_playwright

    failures, errors, foreign = [], [], []
    url = "file://" + os.path.abspath(path)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.on("console", lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"exception: {e}"))
        page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
        page.on("request", lambda r: foreign.append(r.url) if r.url != url else None)
        page.goto(url, wait_until="load")
        sizes = page.evaluate(
            "() => Array.from(document.querySelectorAll('figure svg')).map(s => {"
            " const r = s.getBoundingClientRect(); return [r.width, r.height]; })"
        )
        tables = page.evaluate("() => Array.from(document.querySelectorAll('table')).map(t => t.innerText)")
        title = page.title()
        page.screenshot(path=png, full_page=True)
        browser.close()
    if not sizes:
        failures.append("the page has no plot (no inline SVG in a figure)")
    for k, (w, h) in enumerate(sizes):
        if not (w > 0 and h > 0):
            failures.append(f"plot {k + 1} is drawn {w} x {h} px")
    if not any("tail_rotor.T4" in t for t in tables):
        failures.append("no table names tail_rotor.T4 (the coefficient table)")
    failures.extend(errors)
    failures.extend(f"asked for {u} (the page must be self-contained)" for u in foreign)
    say(f"{path}: '{title}', {len(sizes)} plots, {len(tables)} tables; screenshot {png}")
    return failures


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "reports", "html-check"))
    ap.add_argument("--report", help="a report.html to open instead of a fresh fit's")
    a = ap.parse_args()
    ensure_chromium()
    ensure_playwright()
    os.makedirs(a.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        report = a.report
        if report is None:
            tool(
                "fit", SAMPLE, "--reports-dir", os.path.join(tmp, "reports"), "--fits-dir", os.path.join(tmp, "fits"),
                "--no-recording", cwd=tmp,
            )
            report = os.path.join(tmp, "reports", "sample-flight-fit", "report.html")
        if not os.path.exists(report):
            fail_setup(f"no {report}")
        failures = check_page(report, os.path.join(a.out, "fit-report.png"))
    for f in failures:
        say(f"FAIL: {f}")
    if failures:
        sys.exit(1)
    say("ok")


if __name__ == "__main__":
    main()
