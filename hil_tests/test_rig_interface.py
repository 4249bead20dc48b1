"""Joining a running rig as test equipment does: the README's example as written there
(`aea run --listen`, the address in `runs/<scenario>/rig.json`, python-can's socketcand
bus, `aea_hil.Rig.join`), and the supervisor's test-equipment interface (`--keep-going`,
`restart NAME` and `stop` on standard input)."""

import json
import os
import pathlib
import re
import shlex
import signal
import socket
import subprocess
import time

import can
import pytest

from aea_hil.contract import ID

REPO = pathlib.Path(__file__).resolve().parent.parent
README = REPO / "README.md"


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


def _readme_example() -> tuple[str, str, str]:
    """The README's three blocks after "Test equipment joins the bus of a running rig": the
    command, the python-can lines, the aea_hil lines."""
    text = README.read_text()
    i = text.index("Test equipment joins the bus of a running rig")
    (k0, cmd), (k1, py_can), (k2, py_pkg) = re.findall(r"```(\w*)\n(.*?)```", text[i:], re.S)[:3]
    assert (k0, k1, k2) == ("", "python", "python"), "README: a command block, then two python blocks"
    return cmd.strip(), py_can, py_pkg


@pytest.mark.realtime
def test_readme_example_joins_the_running_rig(aea_bin, tmp_path, monkeypatch):
    """The README's lines as they are written there, run from a directory that has the
    repository's scenarios, with the port changed to a free one (the README's own may be
    taken on a shared machine)."""
    cmd, py_can, py_pkg = _readme_example()
    port = free_port()
    argv = shlex.split(cmd.replace("29536", str(port)))
    assert argv[:2] == ["aea", "run"], cmd
    (tmp_path / "scenarios").symlink_to(REPO / "scenarios")
    p = subprocess.Popen([str(aea_bin), *argv[1:]], cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=open(tmp_path / "run.err", "w"), text=True)
    try:
        first = p.stdout.readline().strip()
        ready = p.stdout.readline().strip()
        assert first == f"aea run: test equipment joins at socketcand://127.0.0.1:{port}/vcan0", first
        assert ready == "aea run: rig ready", (ready, (tmp_path / "run.err").read_text()[-2000:])
        out = tmp_path / "runs" / "paper"  # the README: runs/<scenario>/rig.json
        info = json.loads((out / "rig.json").read_text())
        assert info["listen"] == f"127.0.0.1:{port}"
        assert info["can_url"] == f"socketcand://127.0.0.1:{port}/vcan0"
        assert set(info["processes"]) == {"hub", "ems", "plant"}
        for name, e in info["processes"].items():
            os.kill(e["pid"], 0)  # alive
            assert e["argv"][1] == name, e["argv"]
        # The README's python-can lines.
        ns: dict = {}
        exec(py_can.replace("29536", str(port)), ns)
        bus = ns["bus"]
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
        # The README's aea_hil lines, from the directory the command ran in: they raise if the
        # fault is not acknowledged or the generator does not trip within the second.
        monkeypatch.chdir(tmp_path)
        exec(py_pkg, {})
        assert p.poll() is None, "the joined rig keeps running after the with block"
    finally:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            p.wait(60)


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
