#!/usr/bin/env python3
"""The live view's cost to the rig: the same real-time run three times, without a viewer,
with a raw SSE client reading the page's event stream, and with headless Chromium showing
the page, and the timing figures of each run's summary.json side by side (docs/view.md).

    python3 scripts/view_impact.py [--aea target/release/aea] [--until 180] [--out runs/view-impact]

A documented measurement, not a test: it asserts nothing. Chromium: Debian's `chromium`
(scripts/packages.txt), `--headless=new --no-sandbox`.
"""
import argparse
import json
import pathlib
import re
import shutil
import subprocess
import sys
import threading
import urllib.request

REPO = pathlib.Path(__file__).resolve().parent.parent


def run(aea, until, out, client):
    argv = [aea, "run", str(REPO / "scenarios" / "paper.toml"), "--mode", "realtime", "--init", "trim",
            "--until", str(until), "--out", str(out)]
    if client != "none":
        argv += ["--view", "127.0.0.1:0"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
    viewer, stop = None, threading.Event()
    for line in p.stdout:
        m = re.search(r"live view at (http://\S+/)", line)
        if m and client == "sse":
            def read(url=m.group(1)):
                try:
                    with urllib.request.urlopen(url + "events", timeout=5) as r:
                        while not stop.is_set() and r.read(4096):
                            pass
                except OSError:
                    pass
            viewer = threading.Thread(target=read, daemon=True)
            viewer.start()
        elif m and client == "chromium":
            chromium = shutil.which("chromium") or "chromium"
            viewer = subprocess.Popen([chromium, "--headless=new", "--no-sandbox", "--disable-gpu",
                                       "--remote-debugging-port=0", m.group(1)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if "rig ready" in line:
            break
    for _ in p.stdout:
        pass
    rc = p.wait()
    stop.set()
    if isinstance(viewer, subprocess.Popen):
        viewer.terminate()
        viewer.wait()
    if rc != 0:
        sys.exit(f"view_impact: {' '.join(argv)} exited {rc}")
    return json.loads((out / "summary.json").read_text())["timing"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--aea", default=str(REPO / "target" / "release" / "aea"))
    ap.add_argument("--until", type=float, default=180.0)
    ap.add_argument("--out", default=str(REPO / "runs" / "view-impact"))
    a = ap.parse_args()
    t = {c: run(a.aea, a.until, pathlib.Path(a.out) / c, c) for c in ("none", "sse", "chromium")}

    def dist(d, k):
        return " / ".join(f"{d[k][q]:.1f}" for q in ("p50_us", "p99_us", "p999_us", "max_us"))

    rows = [("frames", lambda d: str(d["frames"])),
            ("`compute_us` p50 / p99 / p99.9 / max", lambda d: dist(d, "compute_us")),
            ("frames over the 200 us budget, raw / corrected",
             lambda d: f"{d['frames_over_budget_raw']} / {d['frames_over_budget_corrected']}"),
            ("`wakeup_lateness_us` p50 / p99 / p99.9 / max", lambda d: dist(d, "wakeup_lateness_us")),
            ("`cyclictest_us` p50 / p99 / p99.9 / max (same run)",
             lambda d: dist(d, "cyclictest_us") if d.get("cyclictest_us") else "-"),
            ("lateness / cyclictest at p99 / p99.9",
             lambda d: "{p99_ratio} / {p999_ratio}".format(**d["wakeup_lateness_vs_cyclictest"])
             if d.get("wakeup_lateness_vs_cyclictest") else "-"),
            ("`overruns_late_wakeup`", lambda d: str(d["overruns_late_wakeup"]))]
    print("| figure | no viewer | SSE client | headless Chromium |")
    print("|---|---|---|---|")
    for name, f in rows:
        print(f"| {name} | " + " | ".join(f(t[c]) for c in ("none", "sse", "chromium")) + " |")


if __name__ == "__main__":
    main()
