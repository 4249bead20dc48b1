"""The soak (`python -m aea_hil.soak`): its "nothing grows" judgement against synthetic
samples (it passes a steady rig and fails each kind of growth), and the tool itself for a
minute of real time (a short soak: samples every 10 s, the reference at 20 s, a fault every
few seconds), which must pass its own checks. The hour is run by hand (docs/reliability.md).
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import pytest

from aea_hil import soak
from conftest import skip_unless_realtime_possible

REPO = __import__("pathlib").Path(__file__).resolve().parent.parent


def _proc(pid, rss, fds=20, iox2=8, segs=5, targets=None):
    return {"pid": pid, "rss_kb": rss, "fds": fds, "iox2_fds": iox2, "shm_segments": segs,
            "fd_targets": targets or ["/dev/null"] * fds}


def _samples(n=7, period=60.0, grow=None):
    """n samples of a steady rig; `grow(i, sample)` changes sample i."""
    out = []
    for i in range(n):
        s = {"t_s": i * period,
             "processes": {"supervisor": _proc(10, 11_000), "hub": _proc(11, 14_000, 17, 0, 0),
                           "ems": _proc(12, 22_000, 27, 16, 5), "plant": _proc(13, 25_000, 37, 20, 10)},
             "instance": {"iox2_nodes": 3, "iox2_node_files": 19, "shm_segments": 10, "dev_shm_entries": 40}}
        if grow:
            grow(i, s)
        out.append(s)
    return out


def test_a_steady_rig_passes():
    v = soak.judge(_samples(), ref_s=120.0)
    assert v["ok"], v["failures"]
    assert v["ref_t_s"] == 120.0 and v["end_t_s"] == 360.0
    assert v["rows"]["hub"]["rss_kb"] == (14_000, 14_000, 14_000 + 2048)


@pytest.mark.parametrize("what, grow, message", [
    # 3 MB more than at the reference: above max(5 % of 14 MB = 700 kB, 2048 kB)
    ("rss", lambda i, s: s["processes"]["hub"].update(rss_kb=14_000 + 600 * i), "hub: RSS grew from 15200 kB"),
    # 5 % of 25 MB is 1250 kB, under the 2048 kB floor: 2100 kB more fails
    ("rss floor", lambda i, s: s["processes"]["plant"].update(rss_kb=25_000 + (2_100 if i == 6 else 0)),
     "plant: RSS grew from 25000 kB"),
    ("fd", lambda i, s: s["processes"]["ems"].update(
        fds=27 + (i >= 5), fd_targets=["/dev/null"] * 27 + (["socket"] if i >= 5 else [])),
     "ems: fds 27 at 120.0 s, 28 at 360.0 s (opened since: ['socket']"),
    ("iox2 fd", lambda i, s: s["processes"]["plant"].update(iox2_fds=20 + i), "plant: iox2_fds 22"),
    ("segment", lambda i, s: s["processes"]["plant"].update(shm_segments=10 + (i == 6)), "plant: shm_segments 10"),
    ("instance files", lambda i, s: s["instance"].update(iox2_node_files=19 + i), "iceoryx2 instance: iox2_node_files 21"),
    ("restart", lambda i, s: s["processes"]["ems"].update(pid=99 if i == 6 else 12), "ems: pid 12 at 120.0 s, 99"),
    ("gone", lambda i, s: s["processes"].__setitem__("hub", {"pid": 11, "gone": True}) if i == 6 else None,
     "hub: not running at the end"),
])
def test_growth_fails(what, grow, message):
    v = soak.judge(_samples(grow=grow), ref_s=120.0)
    assert not v["ok"], what
    assert any(message in f for f in v["failures"]), v["failures"]


def test_supervisor_trace_rows_are_allowed_and_no_more():
    """The supervisor keeps every trace row (2.84 kB/s at 71 columns every 0.1 s, 6.7 MB from
    minute 20 to minute 60): its growth up to that allowance passes, without it or beyond it
    fails; another process gets no allowance."""
    per_s = 71 * 4 / 0.1 / 1024.0

    def grow(extra_kb, who="supervisor"):
        def g(i, s):
            s["processes"][who]["rss_kb"] += int(per_s * s["t_s"]) + (extra_kb if i == 6 else 0)
        return g

    allow = {"supervisor": per_s * 2400.0}
    assert soak.judge(_samples(period=600.0, grow=grow(0)), ref_s=1200.0, allow_kb=allow)["ok"]
    assert not soak.judge(_samples(period=600.0, grow=grow(0)), ref_s=1200.0)["ok"]
    bad = soak.judge(_samples(period=600.0, grow=grow(2_100)), ref_s=1200.0, allow_kb=allow)
    assert not bad["ok"] and "supervisor: RSS grew" in bad["failures"][0], bad["failures"]
    assert "of which 6656 kB its trace rows" in bad["failures"][0], bad["failures"]
    other = soak.judge(_samples(period=600.0, grow=grow(0, "hub")), ref_s=1200.0, allow_kb=allow)
    assert not other["ok"] and other["failures"][0].startswith("hub: RSS grew"), other["failures"]


def test_too_short_a_soak_is_no_verdict():
    v = soak.judge(_samples(n=2), ref_s=120.0)
    assert not v["ok"] and "too short" in v["failures"][0]


def test_the_recorder_check_fails_on_a_missing_frame():
    rec = {"can_log_lines": 100, "hub_frames": 100, "recorded": 100, "tap_drops": 0, "codes": {"run": 0},
           "node_exits": []}
    assert soak.recorder_failures(rec) == []
    bad = copy.deepcopy(rec)
    bad["can_log_lines"] = 99
    assert soak.recorder_failures(bad) == ["recorder: can.log 99 lines, hub carried 100 frames, recorded 100"]


@pytest.mark.realtime
def test_a_one_minute_soak_passes_its_checks(aea_bin, tmp_path):
    skip_unless_realtime_possible("the soak runs the rig")
    out = tmp_path / "soak"
    r = subprocess.run([sys.executable, "-m", "aea_hil.soak", "--minutes", "1", "--sample-s", "10", "--ref-s", "20",
                        "--gap-s", "2", "6", "--seed", "3", "--aea", str(aea_bin),
                        "--scenario", str(REPO / "scenarios" / "paper.toml"), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    report = json.loads((out / "soak.json").read_text())
    assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-3000:])
    assert report["ok"] and report["growth"]["ok"], report["growth"]
    assert len(report["samples"]) >= 6
    assert all(len(s["processes"]) == 4 for s in report["samples"])  # supervisor, hub, ems, plant
    rec = report["recorder"]
    assert rec["can_log_lines"] == rec["hub_frames"] == rec["recorded"] > 50_000, rec
    assert report["faults_applied"] == len(report["faults"]) >= 3, report["faults"]
    assert rec["faults"]["commands"] == len(report["faults"]), rec["faults"]
    assert "| t s | supervisor | ems | hub | plant | instance |" in (out / "soak.md").read_text()


def test_bad_input_is_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "aea_hil.soak", "--minutes", "1", "--aea", str(tmp_path / "nope"),
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.startswith("aea_hil.soak: error: --aea"), r.stderr
    r = subprocess.run([sys.executable, "-m", "aea_hil.soak", "--minutes", "1", "--aea", sys.executable,
                        "--scenario", str(tmp_path / "none.toml"), "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--scenario" in r.stderr, r.stderr
