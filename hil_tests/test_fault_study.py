"""The fault campaign as a seeded study (`python -m aea_hil.fault_study`): the schedule is the
seed's, shards cover it disjointly (from `--shard` and from the schedulers' variables), the
JUnit report lists every scheduled case with its failures marked (a recorded case judged by
a criterion it breaks is a <failure> with that criterion's message), and a small study on
a real-time rig, in two shards merged, passes and parses as CI reads it (junitparser).
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import junitparser
import pytest

import campaign
from conftest import skip_unless_realtime_possible
from aea_hil import contract as k
from aea_hil import fault_study, schedule
from aea_hil.e2e import e2e_protect
from faultrig import Rig

REPO = pathlib.Path(__file__).resolve().parent.parent
SHIPPED = [REPO / s for s in fault_study.SHIPPED]


def _cli(*args, env=None, check_rc=None):
    e = {**os.environ, **(env or {})}
    for var in ("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "JOB_COMPLETION_INDEX"):
        if var not in (env or {}):
            e.pop(var, None)
    r = subprocess.run([sys.executable, "-m", "aea_hil.fault_study", *map(str, args)], capture_output=True, text=True,
                       env=e, cwd=REPO, timeout=600)
    if check_rc is not None:
        assert r.returncode == check_rc, (r.stdout[-2000:], r.stderr[-2000:])
    return r


def test_the_same_seed_gives_the_same_schedule():
    a = fault_study.plan(SHIPPED, 7, 5, (3.0, 12.0))
    assert a == fault_study.plan(SHIPPED, 7, 5, (3.0, 12.0))
    assert a != fault_study.plan(SHIPPED, 8, 5, (3.0, 12.0))
    assert [e.index for e in a] == list(range(15))
    assert {e.scenario for e in a} == {"paper", "mild", "engine_out"}
    names = {c.name for c in schedule.pool()}
    for e in a:
        spec = schedule.by_name(e.case).inject.spec
        assert e.case in names and e.kind == spec.kind.name and e.target == spec.target_name()
        if e.case in schedule.FIXED_DURATION:
            assert e.duration_s == spec.duration_s
        else:
            assert spec.duration_s - 1e-9 <= e.duration_s <= schedule.STRETCH_MAX * spec.duration_s + 0.05
    for scen in ("paper", "mild", "engine_out"):
        starts = [e.start_s for e in a if e.scenario == scen]
        assert starts == sorted(starts) and starts[0] == 5.0 and starts[-1] < 450.0 - fault_study.END_MARGIN_S
    # The command line draws the same schedule.
    ids = _cli("--list", "--seed", 7, "--per-scenario", 5, check_rc=0).stdout.split()
    assert ids == [e.id for e in a]


def test_two_shards_cover_the_schedule_disjointly():
    full = _cli("--list", check_rc=0).stdout.split()
    s0 = _cli("--list", "--shard", "0/2", check_rc=0).stdout.split()
    s1 = _cli("--list", "--shard", "1/2", check_rc=0).stdout.split()
    assert s0 and s1 and not set(s0) & set(s1) and sorted(s0 + s1) == sorted(full)
    # As a Slurm job array and a Kubernetes Indexed Job set them.
    assert _cli("--list", env={"SLURM_ARRAY_TASK_ID": "1", "SLURM_ARRAY_TASK_COUNT": "2"},
                check_rc=0).stdout.split() == s1
    assert _cli("--list", "--shards", 2, env={"JOB_COMPLETION_INDEX": "0"}, check_rc=0).stdout.split() == s0


@pytest.mark.parametrize("args, env, message", [
    (["--shard", "2/2"], {}, "--shard 2/2: expected I/N with 0 <= I < N"),
    (["--shard", "x"], {}, "--shard x: expected I/N"),
    ([], {"JOB_COMPLETION_INDEX": "1"}, "JOB_COMPLETION_INDEX is set: give --shards N"),
    ([], {"SLURM_ARRAY_TASK_ID": "1"}, "SLURM_ARRAY_TASK_ID is set but not SLURM_ARRAY_TASK_COUNT"),
    (["--scenario", "scenarios/none.toml"], {}, "--scenario scenarios/none.toml: no such file"),
    (["--per-scenario", "0"], {}, "--per-scenario 0: expected at least 1"),
])
def test_bad_input_is_exit_2(args, env, message):
    r = _cli("--list", *args, env=env, check_rc=2)
    assert r.stderr.startswith("aea_hil.fault_study: error: ") and message in r.stderr, r.stderr


# --- a recorded case judged by its criteria ------------------------------------------------------

def _frame(name: str, values: dict, counter: int) -> bytes:
    msg = k.message(name)
    data = bytearray(msg.encode({s.name: 0 for s in msg.signals} | values, strict=False))
    did = k.e2e_data_id(name)
    return bytes(e2e_protect(did, data, counter)) if did else bytes(data)


def _recorded(tmp_path, degraded_from: float | None) -> Rig:
    """A bus as the recorder has it (frames put into a rig that never starts): EMS_Status every
    100 ms over 4 s, DegradedGen set from `degraded_from` to 2.5 s (None: never)."""
    rig = Rig("aea", tmp_path, until_s=0.0)
    rig.t0 = 0.0
    for i in range(40):
        t = i * 0.1
        bad = degraded_from is not None and degraded_from <= t < 2.5
        data = _frame("EMS_Status", {"EmsDegraded": int(bad), "DegradedGen": int(bad)}, i % 15)
        rig.frames.append((t, k.ID.EMS_Status, data))
        rig.times.append(t)
    return rig


def test_the_junit_report_lists_every_case_and_marks_failures(tmp_path):
    """Three scheduled faults of drop_epgs_status (EMS_Status.DegradedGen within 0.5 s, clean
    after): one recorded where the EMS reports it (passes), one where it never does (its
    criterion breaks: a <failure> with the criterion's message), one that never ran (<error>)."""
    case = schedule.by_name("drop_epgs_status")
    entries = [schedule.Entry(i, f"paper-{i:04d}-drop_epgs_status", "paper", case.name, "BUS_DROP", "EPGS_Status",
                              5.0 + 10 * i, 1.0) for i in range(3)]
    out = tmp_path / "study"
    for e, degraded in zip(entries[:2], (1.2, None)):
        rig = _recorded(tmp_path / e.id, degraded)
        res = campaign.judge_case(rig, case, 1.0, 2.0, 4.0)
        (out / "cases").mkdir(parents=True, exist_ok=True)
        (out / "cases" / f"{e.id}.json").write_text(json.dumps({"entry": e.to_dict(), "result": res.__dict__,
                                                                "mission_time_s": 155.0, "case_s": 3.0}))
    (out / "rigs").mkdir()
    (out / "rigs" / "paper-all.json").write_text(json.dumps({
        "scenario": "paper", "cases": [], "failures": ["recorder: can.log 99 lines, hub carried 100 frames, recorded 100"],
        "recorder": {"hub_frames": 100, "recorded": 100, "can_log_lines": 99, "tap_drops": 0, "codes": {"run": 0}}}))
    r = fault_study.write_report(out, entries, {"seed": 7})
    assert r == {"tests": 4, "failures": 2, "errors": 1}

    root = ET.parse(out / "junit.xml").getroot()
    cases = {tc.get("name"): tc for tc in root.iter("testcase")}
    assert set(cases) == {e.id for e in entries} | {"paper-all"}
    assert cases[entries[0].id].find("failure") is None and cases[entries[0].id].find("error") is None
    failure = cases[entries[1].id].find("failure")
    assert failure is not None and failure.get("message") == "not detected (EMS_Status.DegradedGen)", failure
    assert cases[entries[2].id].find("error").get("message") == "no result: the case did not run"
    assert cases["paper-all"].find("failure").get("message").startswith("recorder: can.log 99 lines")

    # As CI reads it.
    xml = junitparser.JUnitXml.fromfile(str(out / "junit.xml"))
    by_name = {c.name: c for suite in xml for c in suite}
    assert by_name[entries[0].id].is_passed
    assert isinstance(by_name[entries[1].id].result[0], junitparser.Failure)
    assert by_name[entries[1].id].result[0].message == "not detected (EMS_Status.DegradedGen)"
    assert isinstance(by_name[entries[2].id].result[0], junitparser.Error)
    table = (out / "results.md").read_text()
    assert "| paper-0001-drop_epgs_status | paper | drop_epgs_status |" in table and "not detected" in table


@pytest.mark.realtime
@pytest.mark.campaign
def test_a_small_study_in_two_shards(aea_bin, tmp_path):
    """Four faults on the paper mission, in two shards (one real-time rig each), merged."""
    skip_unless_realtime_possible("the study runs rigs")
    args = ["--scenario", REPO / "scenarios" / "paper.toml", "--per-scenario", 4, "--gap-s", 1, 3, "--seed", 11,
            "--aea", aea_bin]
    full = _cli("--list", *args, check_rc=0).stdout.split()
    for i in (0, 1):
        r = _cli(*args, "--shard", f"{i}/2", "--out", tmp_path / f"s{i}")
        assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
        mine = {c.name for suite in junitparser.JUnitXml.fromfile(str(tmp_path / f"s{i}" / "junit.xml")) for c in suite}
        assert mine == set(full[i::2]) | {f"paper-shard{i}of2"}
    r = _cli("merge", tmp_path / "s0", tmp_path / "s1", "--out", tmp_path / "all", check_rc=0)
    xml = junitparser.JUnitXml.fromfile(str(tmp_path / "all" / "junit.xml"))
    cases = {c.name: c for suite in xml for c in suite}
    assert set(cases) == set(full) | {"paper-shard0of2", "paper-shard1of2"}
    assert all(c.is_passed for c in cases.values()), {n: c.result for n, c in cases.items() if not c.is_passed}
    rows = (tmp_path / "all" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + len(full) and all(",PASS," in row for row in rows[1:]), rows
