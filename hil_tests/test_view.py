"""The live view in a real browser: `aea run --view` serves its page while the rig runs in
real time; Debian's Chromium, headless, driven by Selenium through Debian's chromedriver
(an explicit path: Selenium Manager's downloads cannot work on these machines), checks
that the plots move, injects a fault from the page and finds its acknowledgement both on
the bus (a python-can socketcand client, decoded with cantools) and on the page; a second
viewer that never reads changes nothing for the first. The screenshot is saved as
`hil_tests/artifacts/view.png`.

Skipped only when Chromium or chromedriver is missing and not under CI (CI=true runs it).
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import shutil
import socket
import subprocess
import threading
import time
import urllib.parse
import urllib.request

import can
import pytest

from aea_hil import contract
from aea_hil.contract import DB, ID, AckStatus, FaultKind

REPO = pathlib.Path(__file__).resolve().parent.parent
ARTIFACTS = pathlib.Path(__file__).resolve().parent / "artifacts"
CHROMEDRIVER = pathlib.Path("/usr/bin/chromedriver")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
VIEW_LINE = re.compile(r"^aea run: live view at (http://\S+?)/?$")
JOINS = re.compile(r"^aea run: test equipment joins at socketcand://([\d.]+):(\d+)/(\w+)")
# Test phase of the run (trim: the test starts at once): long enough for every step below on a
# loaded machine (a CI trial beside two builds took more than 25 s to reach the stalled-viewer
# step, and the run had ended); the test ends it with `stop` as soon as it is done.
TEST_S = 240

_have_browser = CHROMEDRIVER.exists() and pathlib.Path(CHROMIUM).exists()
if not _have_browser and os.environ.get("CI") != "true":
    pytestmark = pytest.mark.skip(reason="chromium and chromium-driver are not installed "
                                         "(scripts/install-deps.sh installs them; under CI=true this test runs)")


class ViewRun:
    """`aea run --mode realtime --view 127.0.0.1:0` on the paper scenario, a short test phase."""

    def __init__(self, aea_bin, out: pathlib.Path):
        self.out = out
        argv = [str(aea_bin), "run", str(REPO / "scenarios" / "paper.toml"), "--mode", "realtime",
                "--init", "trim", "--until", "", "--out", str(out), "--view", "127.0.0.1:0",
                "--rt-priority", "0", "--cyclictest", "off"]
        self.argv = argv
        self.lines: list[str] = []

    def start(self):
        # the test start of the paper case with --init trim: the plant's first trace row
        test_start = 150.0
        self.argv[self.argv.index("--until") + 1] = str(test_start + TEST_S)
        self.out.mkdir(parents=True, exist_ok=True)
        self.p = subprocess.Popen(self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=open(self.out / "run.log", "w"), text=True, bufsize=1)
        self.url = self.bus = None
        deadline = time.time() + 60
        while time.time() < deadline:
            line = self.p.stdout.readline()
            if not line:
                raise AssertionError(f"aea run ended: {(self.out / 'run.log').read_text()[-1500:]}")
            line = line.rstrip("\n")
            self.lines.append(line)
            if m := VIEW_LINE.match(line):
                self.url = m.group(1)
            if m := JOINS.match(line):
                self.bus = (m.group(1), int(m.group(2)), m.group(3))
            if line.startswith("aea run: rig ready"):
                break
        assert self.url, f"no 'live view at' line on stdout: {self.lines}"
        assert self.bus, f"no 'test equipment joins at' line: {self.lines}"
        threading.Thread(target=lambda: [self.lines.append(x.rstrip()) for x in self.p.stdout], daemon=True).start()

    def stop(self) -> int:
        if self.p.poll() is None:
            self.p.stdin.write("stop\n")
            self.p.stdin.flush()
        return self.p.wait(120)


@pytest.fixture
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1400,1700"):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=opts)
    drv.set_script_timeout(10)
    yield drv
    drv.quit()


def _js(drv, expr: str):
    return drv.execute_script(f"return {expr};")


def _wait(pred, timeout_s: float, what: str):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def _state(url: str) -> dict:
    with urllib.request.urlopen(url + "/api/state", timeout=5) as r:
        return json.load(r)


@pytest.mark.realtime
def test_the_page_plots_live_and_injects_a_fault(aea_bin, tmp_path, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    run = ViewRun(aea_bin, tmp_path / "run")
    run.start()
    host, port, channel = run.bus
    bus = can.Bus(interface="socketcand", host=host, port=port, channel=channel)
    acks: list[dict] = []
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            m = bus.recv(0.1)
            if m is not None and m.arbitration_id == ID.FIU_FaultAck:
                acks.append(DB.decode_message(m.arbitration_id, m.data, decode_choices=False))

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        browser.get(run.url + "/")
        _wait(lambda: _js(browser, "window.aeaView && window.aeaView.updates") or 0, 15, "the first event")

        # The plots move: over 2 s of wall time, >= 10 updates a second reach the page, the
        # newest simulated time advances by about the wall time (real time) and every plot
        # grows.
        t0, u0 = _js(browser, "aeaView.lastT"), _js(browser, "aeaView.updates")
        n0 = _js(browser, "aeaView.plots.power.data[0].length")
        v0 = _js(browser, "aeaView.plots.channelVoltage.data[1].length")
        time.sleep(2.0)
        t1, u1 = _js(browser, "aeaView.lastT"), _js(browser, "aeaView.updates")
        n1 = _js(browser, "aeaView.plots.power.data[0].length")
        v1 = _js(browser, "aeaView.plots.channelVoltage.data[1].length")
        assert u1 - u0 >= 20, f"{u1 - u0} events in 2 s (expected >= 10 a second)"
        assert t1 - t0 >= 1.0, f"simulated time moved {t1 - t0} s in 2 s of wall time"
        assert n1 - n0 >= 10 and v1 - v0 >= 10, (n0, n1, v0, v1)
        last_power = _js(browser, "aeaView.plots.power.data[1][aeaView.plots.power.data[1].length-1]")
        assert 20.0 < last_power < 200.0, f"total power {last_power} kW"
        ems = _state(run.url)["ems"]
        assert ems["state"] in DB.get_message_by_name("EMS_Heartbeat").get_signal_by_name("EmsState").choices.values() \
            and ems["heartbeat_age_ms"] < 1000, ems
        assert ems["state"] in browser.find_element(By.ID, "ems").text
        assert "EMS" in browser.find_element(By.ID, "nodes").text
        # every load channel's LoadMeas_* frame, named as the contract names the channels
        chans = [c["name"] for c in _state(run.url)["channels"] if c["frames"] > 0]
        assert len(chans) == len(contract.CHANNELS), chans
        assert all(c in browser.find_element(By.ID, "channels").text for c in chans)

        # A second viewer that connects and never reads: the first keeps its rate.
        where = urllib.parse.urlsplit(run.url)
        stalled = socket.create_connection((where.hostname, where.port))
        stalled.sendall(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        _wait(lambda: _state(run.url)["timing"]["viewers"] == 2, 5, "two viewers")
        u2 = _js(browser, "aeaView.updates")
        time.sleep(1.0)
        assert _js(browser, "aeaView.updates") - u2 >= 10, "the first viewer slowed down with a stalled second"

        # A fault from the page: the generator derated to 60 % for 0.5 s (GEN_DERATE, param
        # 400 per mille), acknowledged by the plant (ACCEPTED, then EXPIRED).
        Select(browser.find_element(By.ID, "fault-kind")).select_by_value(FaultKind.GEN_DERATE.name)
        for field, value in (("fault-target", "0"), ("fault-param", "400"), ("fault-duration", "0.5")):
            e = browser.find_element(By.ID, field)
            e.clear()
            e.send_keys(value)
        browser.find_element(By.ID, "inject").click()
        seq = _wait(lambda: _js(browser, "aeaView.lastInjected"), 5, "the page's answer to Inject")
        ack = _wait(lambda: next((a for a in acks if a["FaultSeq"] == seq
                                  and a["FaultAckStatus"] == AckStatus.ACCEPTED.value), None), 5,
                    f"FIU_FaultAck ACCEPTED for FaultSeq {seq} on the bus")
        assert ack["FaultKind"] == FaultKind.GEN_DERATE.value
        _wait(lambda: browser.find_elements(
            By.CSS_SELECTOR, f'#faults tr[data-seq="{seq}"] .ack[data-status="{AckStatus.ACCEPTED.name}"]'), 5,
            "the acknowledgement on the page")
        _wait(lambda: browser.find_elements(
            By.CSS_SELECTOR, f'#faults tr[data-seq="{seq}"] .ack[data-status="{AckStatus.EXPIRED.name}"]'), 5,
            "the fault's expiry on the page")
        ARTIFACTS.mkdir(exist_ok=True)
        browser.save_screenshot(str(ARTIFACTS / "view.png"))
        stalled.close()

        # `aea view --run-dir` attaches to the same running rig from its rig.json.
        attach = subprocess.Popen([str(aea_bin), "view", "--run-dir", str(run.out), "--listen", "127.0.0.1:0"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            line = attach.stdout.readline().strip()
            m = re.match(r"^aea view: live view at (http://\S+?)/?$", line)
            assert m, f"{line!r} {attach.stderr.read() if attach.poll() is not None else ''}"
            other = m.group(1)
            st = _wait(lambda: (lambda s: s if s["timing"]["records"] >= 5 and "EMS" in s["nodes"] else None)(
                _state(other)), 10, "telemetry and bus frames in the attached view")
            assert st["telemetry_error"] is None and st["bus_error"] is None, st
            assert st["timing"]["sim_s"] > 150.0, st["timing"]
        finally:
            attach.terminate()
            assert attach.wait(10) == 0, attach.stderr.read()
    finally:
        stop.set()
        watcher.join(2)
        bus.shutdown()
        rc = run.stop()
    assert rc == 0, (run.out / "run.log").read_text()[-1500:]


def test_a_bad_view_address_is_bad_input(aea_bin, tmp_path):
    r = subprocess.run([str(aea_bin), "run", "--view", "nowhere", "--init", "trim", "--until", "151",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--view nowhere" in lines[0] and "HOST:PORT" in lines[0], r.stderr


def test_aea_view_without_a_rig_is_bad_input(aea_bin, tmp_path):
    r = subprocess.run([str(aea_bin), "view", "--run-dir", str(tmp_path)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr
    assert "rig.json" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
