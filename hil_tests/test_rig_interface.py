"""Joining a running rig as test equipment does: the README's python-can example against
`aea run --listen`, the address in `rig.json`, and the supervisor's test-equipment
interface (`--keep-going`, `restart NAME` and `stop` on standard input)."""

import json
import os
import signal
import socket
import subprocess
import time

import can
import pytest

from aea_hil.contract import ID


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def rig(aea_bin, tmp_path):
    port = free_port()
    p = subprocess.Popen(
        [str(aea_bin), "run", "--mode", "realtime", "--init", "trim", "--until", "200",
         "--listen", f"127.0.0.1:{port}", "--keep-going", "--rt-priority", "0", "--cyclictest", "off",
         "--out", str(tmp_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=open(tmp_path / "run.err", "w"), text=True)
    first = p.stdout.readline().strip()
    ready = p.stdout.readline().strip()
    yield p, port, tmp_path, first, ready
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        p.wait(30)


def test_readme_example_joins_the_running_rig(rig):
    p, port, out, first, ready = rig
    assert first == f"aea run: test equipment joins at socketcand://127.0.0.1:{port}/vcan0", first
    assert ready == "aea run: rig ready", ready
    info = json.loads((out / "rig.json").read_text())
    assert info["listen"] == f"127.0.0.1:{port}"
    assert info["can_url"] == f"socketcand://127.0.0.1:{port}/vcan0"
    assert set(info["processes"]) == {"hub", "ems", "plant"}
    for name, e in info["processes"].items():
        os.kill(e["pid"], 0)  # alive
        assert e["argv"][1] == name, e["argv"]
    # The README's line, as written there, with the port chosen by --listen.
    bus = can.Bus(interface="socketcand", host="127.0.0.1", port=port, channel="vcan0")
    try:
        ids = set()
        deadline = time.time() + 5
        want = {ID.EMS_SspcCmdCab, ID.EPGS_Status}
        while time.time() < deadline and not want <= ids:
            m = bus.recv(0.5)
            if m is not None:
                ids.add(m.arbitration_id)
        assert want <= ids, f"EMS and EPGS frames on the joined bus: {sorted(ids)}"
    finally:
        bus.shutdown()


def test_a_killed_node_is_restarted_through_the_supervisor(rig):
    p, port, out, _, _ = rig
    info = json.loads((out / "rig.json").read_text())
    old = info["processes"]["ems"]["pid"]
    os.kill(old, signal.SIGKILL)
    time.sleep(0.5)
    p.stdin.write("restart ems\n")
    p.stdin.flush()
    line = p.stdout.readline().strip()
    assert line.startswith("aea run: restarted ems pid "), line
    new = json.loads((out / "rig.json").read_text())["processes"]["ems"]["pid"]
    assert new != old and line.endswith(str(new))
    os.kill(new, 0)
    time.sleep(1.0)
    p.stdin.write("stop\n")
    p.stdin.flush()
    assert p.wait(60) == 0, (out / "run.err").read_text()[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert [e["process"] for e in s["node_exits"]] == ["ems"]
    assert "SIGKILL" in s["node_exits"][0]["status"]
    assert s["mode"] == "realtime" and s["critical_loads_shed"] == 0
    assert json.loads((out / "ems.json").read_text())["frames_accepted"] > 0
