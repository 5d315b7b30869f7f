"""The viewer's page for every shipped example: is each under 10 MB?

``python -m experiments.08_viewer [--plans DIR] [--scenes NAME ...] [-o OUT]`` plans
every scene in ``examples/*.toml`` (not the sweep files) with ``reconfig plan`` into
``DIR/<scene>/`` (default a folder under the system's temporary folder), or reuses a
``DIR/<scene>/plan.json`` already there, then writes ``DIR/<scene>/plan.html`` with
``reconfig view`` (the default 120 frames) and records its size. Writes
``OUT/sizes.json`` and ``OUT/report.md`` (default ``experiments/results/08_viewer/``)
after each scene, so a run stopped early keeps the scenes it finished. The pages
themselves (5-9 MB each) are not kept in the repository.

``--screenshot NAME`` also loads ``DIR/NAME/plan.html`` in Debian's headless Chromium
(selenium, ``/usr/bin/chromium`` and ``/usr/bin/chromedriver``) at its middle frame and
writes ``OUT/viewer-NAME.png`` (the README's picture).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tomllib

from reconfig.io.atomic_files import atomic_write_text

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
LIMIT = 10_000_000  # bytes: the "under 10 MB"


def example_scenes() -> list[str]:
    """The shipped scenes (files with agents, not sweeps): planar first, then spatial."""
    scenes = []
    for path in sorted(EXAMPLES.glob("*.toml")):
        top = tomllib.loads(path.read_text())
        if "agents" in top:
            scenes.append((top.get("dimension", 2), path.stem))
    return [name for _, name in sorted(scenes)]


def _reconfig(*args: str) -> tuple[int, str, float]:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "reconfig", *args], capture_output=True, text=True, cwd=ROOT
    )
    return done.returncode, (done.stdout + done.stderr).strip(), time.perf_counter() - start


def measure(name: str, plans: Path) -> dict:
    """Plan ``name`` (unless its plan is in ``plans``), write its page, measure it."""
    folder = plans / name
    row: dict = {"scene": name}
    if (folder / "plan.json").exists():
        row["plan"] = "reused"
        if (folder / "timings.json").exists():  # the planner's own time, when it made it
            row["plan_s"] = round(json.loads((folder / "timings.json").read_text())["total_s"], 1)
    else:
        code, text, seconds = _reconfig(
            "plan", str(EXAMPLES / f"{name}.toml"), "-o", str(folder), "-q"
        )
        row.update(plan=f"exit {code}", plan_s=round(seconds, 1))
        if not (folder / "plan.json").exists():
            row["error"] = text[-500:]
            return row
    plan = json.loads((folder / "plan.json").read_text())
    row.update(status=plan["status"], steps=len(plan["steps"]), dimension=plan["dimension"])
    page = folder / "plan.html"
    code, text, seconds = _reconfig("view", str(folder / "plan.json"), "-o", str(page))
    row.update(view=f"exit {code}", view_s=round(seconds, 1))
    if code != 0:
        row["error"] = text[-500:]
        return row
    size = page.stat().st_size
    row.update(bytes=size, megabytes=round(size / 1e6, 2), under_10_mb=size < LIMIT)
    return row


def report(rows: list[dict], pending: list[str]) -> str:
    lines = [
        "# 08 viewer: page sizes of the shipped examples",
        "",
        "`python -m experiments.08_viewer`: each example planned with `reconfig plan`, then",
        "`reconfig view PLAN -o plan.html` (120 frames at most, plotly.js embedded: about",
        "4.8 MB of each page). Limit: 10 MB (10,000,000 bytes).",
        "",
        "plan s: the wall time of `reconfig plan`, or the planner's `total_s` of a reused",
        "plan (its `timings.json`); view s: the wall time of `reconfig view`, start-up included.",
        "",
        "| scene | dim | status | steps | plan s | view s | page bytes | MB | < 10 MB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "bytes" not in r:
            lines.append(f"| {r['scene']} | | failed: {r.get('error', '')[:80]} | | | | | | |")
            continue
        lines.append(
            f"| {r['scene']} | {r['dimension']} | {r['status']} | {r['steps']} | "
            f"{r.get('plan_s', r['plan'])} | {r['view_s']} | {r['bytes']} | {r['megabytes']} | "
            f"{'yes' if r['under_10_mb'] else '**no**'} |"
        )
    if pending:
        lines += ["", f"Not measured (the run stopped before them): {', '.join(pending)}."]
    return "\n".join(lines) + "\n"


def screenshot(page: Path, target: Path, size=(1280, 800)) -> None:
    """A screenshot of the viewer's ``page`` at its middle frame, as a PNG."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        f"--window-size={size[0]},{size[1]}",
    ):
        options.add_argument(flag)  # fmt: skip
    chrome = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        chrome.get(page.resolve().as_uri())
        for _ in range(300):
            if chrome.execute_script("return !!window.reconfigViewer"):
                break
            time.sleep(0.2)
        chrome.execute_script(
            "window.reconfigViewer.show(Math.floor(window.reconfigViewer.frames / 2))"
        )
        time.sleep(3.0)
        target.write_bytes(chrome.get_screenshot_as_png())
    finally:
        chrome.quit()


def main(argv=None) -> int:
    scenes = example_scenes()
    parser = argparse.ArgumentParser(prog="python -m experiments.08_viewer")
    parser.add_argument("--plans", type=Path, help="folder of DIR/<scene>/plan.json (reused)")
    parser.add_argument("--scenes", nargs="+", default=scenes, choices=scenes)
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "experiments/results/08_viewer")
    parser.add_argument("--screenshot", metavar="NAME", choices=scenes, help="picture a page")
    args = parser.parse_args(argv)
    plans = args.plans or Path(tempfile.gettempdir()) / "reconfig-08-viewer"
    plans.mkdir(parents=True, exist_ok=True)
    args.output.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    for k, name in enumerate(args.scenes):
        rows.append(measure(name, plans))
        print(json.dumps(rows[-1]), flush=True)
        atomic_write_text(args.output / "sizes.json", json.dumps(rows, indent=2) + "\n")
        atomic_write_text(args.output / "report.md", report(rows, args.scenes[k + 1 :]))
    if args.screenshot:
        screenshot(
            plans / args.screenshot / "plan.html", args.output / f"viewer-{args.screenshot}.png"
        )
    return 0 if all(r.get("under_10_mb") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
