"""`aea_hil`, the Python package a test engineer writes against, on real rigs: the context
manager starts `aea run` and stops it cleanly (every file kept), faults injected by name are
acknowledged and seen on the bus, a second client joins from the run directory, bad names
fail with one clear message; in real time and in lock-step. Each rig runs a few seconds."""

import importlib.resources
import json
import os
import pathlib
import re

import pytest

import aea_hil
from aea_hil import ContractError, InjectError, Rig, RigJoinError, WaitForError
from aea_hil.contract import AckStatus, Applier, FaultKind, frame_id

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = REPO / "scenarios" / "paper.toml"
UNTIL_S = 170  # 20 s of test phase at most: every rig here is stopped before that


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


@pytest.mark.realtime
def test_realtime_rig_injects_waits_joins_and_stops_cleanly(aea_bin, tmp_path):
    out = tmp_path / "rt"
    with Rig(SCENARIO, mode="realtime", out=out, aea=aea_bin, until_s=UNTIL_S, rt_priority=0) as rig:
        pids = {name: rig.pid(name) for name in ("hub", "ems", "plant")}
        assert all(_alive(p) for p in pids.values()) and rig.alive()
        assert re.fullmatch(r"socketcand://127\.0\.0\.1:\d+/vcan0", rig.url)

        # A bus fault by name: the hub's FIU acknowledges it, the EMS sees its generator
        # status go stale, and healthy again once the fault is over.
        drop = rig.inject("bus_drop", duration_s=1.0, message="EPGS_Status")
        assert (drop.kind, drop.status, drop.applier) == (FaultKind.BUS_DROP, AckStatus.ACCEPTED, Applier.BUS)
        lost = rig.wait_for("EMS_Status.DegradedGen", timeout_s=1.0, value=1)
        assert drop.t_sent_s < lost.t_s < drop.t_sent_s + 1.0
        assert lost.signals["EmsDegraded"] == 1
        back = rig.wait_for("EMS_Status.DegradedGen", timeout_s=3.0, value=0, since_s=lost.t_s)
        assert back.t_s > drop.t_sent_s + 1.0  # not before the fault's end

        # A plant fault: the generator trips (the plant acknowledges it).
        trip = rig.inject("GEN_FAIL", duration_s=0.5)
        assert trip.applier == Applier.PLANT
        s = rig.wait_for("EPGS_Status.GenTripped", timeout_s=1.0)
        assert s.value == 1 and s.t_s >= trip.t_sent_s

        # Bad names: one clear line, nothing sent.
        sent = len(rig.decoded("TEST_FaultCmd"))
        with pytest.raises(ContractError, match=r"TEST_FaultCmd\.FaultKind has no fault 'gen_fial'; expected one of: "
                                                r"bus_drop, .*gen_fail"):
            rig.inject("gen_fial")
        with pytest.raises(ContractError, match=r"aea\.dbc: EMS_Status has no signal DegradedGenerator"):
            rig.wait_for("EMS_Status.DegradedGenerator")
        with pytest.raises(ContractError, match=r"aea\.dbc has no message EMS_Stat$"):
            rig.wait_for("EMS_Stat.DegradedGen")
        with pytest.raises(ContractError, match=r"EMS_Status\.EmsState has no value 'SHED'; expected one of: .*SHEDDING"):
            rig.wait_for("EMS_Status.EmsState", value="SHED")
        with pytest.raises(ContractError, match=r"expected MESSAGE\.SIGNAL"):
            rig.wait_for("DegradedGen")
        # A wait that cannot be met fails with what it saw.
        with pytest.raises(WaitForError, match=r"EMS_Status\.EmsState: no frame with value 'FAULT' within 0\.3 s "
                                               r"\(\d+ frames of EMS_Status read, last value \d\)"):
            rig.wait_for("EMS_Status.EmsState", timeout_s=0.3, value="FAULT")

        # A second client joins from the run directory, injects, and leaves the rig running.
        with Rig.join(out) as joined:
            assert joined.info["supervisor_pid"] == rig.info["supervisor_pid"]
            cab = joined.inject("sensor_stuck", duration_s=0.3, target="Fcs")
            assert cab.applier == Applier.PLANT
            joined.wait_for("EMS_Heartbeat.EmsState", timeout_s=1.0, value=lambda v: True)
        assert rig.alive()
        assert len(rig.decoded("TEST_FaultCmd")) == sent + 1  # the joined client's, and no bad one
    assert rig.exit_status == 0
    assert not any(_alive(p) for p in pids.values())

    # The run's files, kept: the faults are in can.log, the summary and the trace are there.
    log = rig.can_log()
    cmds = [m for m in log if m.arbitration_id == frame_id("TEST_FaultCmd")]
    assert len(cmds) == 3
    acks = [m for m in log if m.arbitration_id == frame_id("FIU_FaultAck")]
    assert len(acks) >= 3
    s = rig.summary()
    assert s["mode"] == "realtime" and s["critical_loads_shed"] == 0
    trace = rig.trace()
    assert len(trace["t_s"]) > 10 and len(trace["total_power_kw"]) == len(trace["t_s"])

    # The run is over: joining it now fails with the reason.
    with pytest.raises(RigJoinError, match=r"rig\.json: supervisor_pid \d+ is not running \(that run has ended\)"):
        Rig.join(out)


def test_lockstep_rig_injects_a_plant_fault_and_stops_cleanly(aea_bin, tmp_path):
    with Rig(SCENARIO, mode="lockstep", out=tmp_path / "ls", aea=aea_bin, until_s=UNTIL_S) as rig:
        trip = rig.inject("gen_fail", duration_s=0.5)
        assert (trip.status, trip.applier) == (AckStatus.ACCEPTED, Applier.PLANT)
        rig.wait_for("EPGS_Status.GenTripped", timeout_s=1.0, value=1)
    # `stop` ended the lock-step run early and cleanly: the plant wrote its report.
    assert rig.exit_status == 0
    assert rig.summary()["mode"] == "lockstep"
    assert json.loads((rig.run_dir / "plant.json").read_text())["stopped_early"] is True
    assert any(m.arbitration_id == frame_id("TEST_FaultCmd") for m in rig.can_log())


def test_the_installed_package_carries_this_checkouts_dbc():
    """`pip install ./python` copied can_dbc/aea.dbc into the package (not a dangling link);
    a venv older than the DBC fails here (make venv reinstalls when aea.dbc changes)."""
    installed = importlib.resources.files("aea_hil") / "aea.dbc"
    assert installed.read_bytes() == (REPO / "can_dbc" / "aea.dbc").read_bytes()


def test_rig_errors_before_any_process(aea_bin, tmp_path):
    with pytest.raises(FileNotFoundError, match=r"missing\.toml: no such scenario file"):
        Rig(tmp_path / "missing.toml", aea=aea_bin)
    with pytest.raises(ValueError, match=r"mode 'fast': expected one of lockstep, realtime"):
        Rig(SCENARIO, mode="fast", aea=aea_bin)
    with pytest.raises(RigJoinError, match=r"rig\.json: No such file or directory \(is aea run running with --out "):
        Rig.join(tmp_path)
    with pytest.raises(aea_hil.RigRunError, match=r"Rig\.inject: not on the bus \(use `with Rig\(\.\.\.\) as rig:`"):
        Rig(SCENARIO, aea=aea_bin, out=tmp_path / "never").inject("gen_fail")
    assert aea_hil.Rig is Rig


def test_the_fault_test_of_docs_testing_md_is_the_suites_and_ten_lines_or_fewer():
    doc = (REPO / "docs" / "testing.md").read_text()
    m = re.search(r"<!-- the file hil_tests/test_docs_example\.py -->\n```python\n(.*?)```\n", doc, re.S)
    assert m, "docs/testing.md: the example block after its marker comment"
    assert m.group(1) == (REPO / "hil_tests" / "test_docs_example.py").read_text()
    lines = [line for line in m.group(1).splitlines() if line.strip()]
    assert len(lines) <= 10, lines


# --- the pytest plugin, in a pytest of its own (pytester): what reaches aea_hil.Rig ---------

PLUGIN_PROBE = """
import pytest
import aea_hil

seen = {}

class FakeRig:
    def __init__(self, **kw):
        seen.update(kw)
    def __enter__(self):
        return self
    def __exit__(self, *exc):
        return False

@pytest.fixture(autouse=True)
def _fake(monkeypatch):
    monkeypatch.setattr(aea_hil, "Rig", FakeRig)

@pytest.fixture
def aea_bin():
    return "/opt/aea"

@pytest.mark.aea_rig(scenario="scen/s.toml", until_s=170, keep_going=True)
def test_marker(rig):
    assert seen["scenario"].name == "s.toml" and seen["scenario"].is_file()
    assert (seen["mode"], seen["until_s"], seen["keep_going"], seen["rt_priority"], seen["aea"]) == \\
        ("lockstep", 170, True, 0, "/opt/aea")
    assert seen["out"].name == "run"

@pytest.mark.aea_rig(scenario="scen/missing.toml")
def test_missing_scenario(rig):
    pass

@pytest.mark.aea_rig("scen/s.toml")
def test_positional(rig):
    pass
"""


def test_the_plugin_passes_marker_and_options_to_the_rig(pytester):
    pytester.mkdir("scen")
    (pytester.path / "scen" / "s.toml").write_text("")
    pytester.makepyfile(test_probe=PLUGIN_PROBE)
    r = pytester.runpytest_inprocess("-p", "no:cacheprovider", "--aea-mode", "lockstep", "--aea-rt-priority", "0")
    r.assert_outcomes(passed=1, errors=2)
    text = r.stdout.str()
    assert re.search(r"FileNotFoundError: aea_rig scenario scen/missing\.toml: not found from the working "
                     r"directory nor from \S+ or its parents", text), text
    assert "TypeError: aea_rig: keywords only (scenario=..., mode=...)" in text, text
