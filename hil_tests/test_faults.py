"""The fault campaign on the userspace hub, in real time: two shared rigs (`faultrig.Rig`),
one per table of `campaign` (`CASES_A` bus and plant faults, `CASES_B` node faults); one
test per case, asserting its result, and the recorder check of each run.

The cases, their criteria and the runner are `campaign.py`; the table of the last run is
`hil_tests/artifacts/fault_campaign.md` (and `.json`), the candump slice of a failing case
`hil_tests/artifacts/<case>.log`.

Environment: `FAULT_CAMPAIGN=0` skips the campaign.
"""

from __future__ import annotations

import os

import pytest

import campaign
from faultrig import Rig

pytestmark = [
    pytest.mark.campaign,
    pytest.mark.realtime,
    pytest.mark.skipif(os.environ.get("FAULT_CAMPAIGN") == "0", reason="FAULT_CAMPAIGN=0"),
]

SIM_S = 400.0  # simulated seconds each rig may run after the test start (150 s)

_RESULTS: dict[str, tuple[list[campaign.Result], dict]] = {}


def _run(name, aea_bin, tmp_path_factory, cases):
    if name not in _RESULTS:
        out = tmp_path_factory.mktemp(name)
        rig = Rig(aea_bin, out, until_s=150.0 + SIM_S)
        _RESULTS[name] = campaign.campaign(rig, cases)
        campaign.write_table(_RESULTS, aea_bin=aea_bin)
    return _RESULTS[name]


@pytest.fixture(scope="module")
def run_a(aea_bin, tmp_path_factory):
    return _run("run_a_bus_and_plant_faults", aea_bin, tmp_path_factory, campaign.CASES_A)


@pytest.fixture(scope="module")
def run_b(aea_bin, tmp_path_factory):
    return _run("run_b_node_faults", aea_bin, tmp_path_factory, campaign.CASES_B)


def _result(results, name):
    return next(r for r in results if r.name == name)


@pytest.mark.parametrize("name", ["baseline"] + [c.name for c in campaign.CASES_A])
def test_bus_and_plant_fault(run_a, name):
    r = _result(run_a[0], name)
    assert r.passed, f"{name}: {r.errors} (candump: hil_tests/artifacts/{name}.log)"


@pytest.mark.parametrize("name", ["baseline"] + [c.name for c in campaign.CASES_B])
def test_node_fault(run_b, name):
    r = _result(run_b[0], name)
    assert r.passed, f"{name}: {r.errors} (candump: hil_tests/artifacts/{name}.log)"


@pytest.mark.parametrize("run", ["a", "b"])
def test_recorder_missed_nothing_while_faults_ran(run, run_a, run_b):
    rec = (run_a if run == "a" else run_b)[1]
    assert rec["can_log_lines"] == rec["hub_frames"] == rec["recorded"], rec
    assert rec["tap_drops"] == 0, rec
    assert rec["codes"]["run"] == 0, rec


def test_no_node_died_but_those_the_node_faults_killed(run_a, run_b):
    """aea run --keep-going lists every node that ended during the run (summary.json
    node_exits): none in run A; in run B only the ones its cases killed (SIGKILL of the EMS
    and of the plant; the SIGTERM'd EMS ends cleanly)."""
    assert run_a[1]["node_exits"] == [], run_a[1]["node_exits"]
    exits = sorted((e["process"], e["status"]) for e in run_b[1]["node_exits"])
    assert [p for p, _ in exits] == ["ems", "plant"] and all("9" in s or "KILL" in s for _, s in exits), exits
