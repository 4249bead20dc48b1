"""The rig as a test engineer drives it for fault insertion: hub, EMS and plant started
here as separate real-time processes (as `aea run --mode realtime` does), a python-can
monitor recording every frame of the bus, and a python-can sender for the fault-insertion
frames of `aea.dbc` (`TEST_FaultCmd` 0x7D0, answered by `FIU_FaultAck` 0x7D1).

Times are wall-clock seconds (`time.time()`, the same clock as the hub's frame stamps
in real time), reported relative to the rig's start.
"""

from __future__ import annotations

import bisect
import json
import os
import pathlib
import re
import signal
import subprocess
import threading
import time

import can
import cantools

REPO = pathlib.Path(__file__).resolve().parent.parent
SCENARIO = REPO / "scenarios" / "paper.toml"

# FaultKind of aea.dbc
CLEAR, BUS_DROP, BUS_DELAY, BUS_CORRUPT, BUS_REPLAY, BUS_OFF_NODE, BABBLING = 0, 2, 3, 4, 5, 6, 7
GEN_FAIL, GEN_DERATE, SENSOR_STUCK, SENSOR_DRIFT, SENSOR_NOISE = 8, 9, 10, 11, 12
SSPC_STUCK_CLOSED, SSPC_STUCK_OPEN, ECS_CANNOT_REDUCE, LOAD_OVERDRAW = 13, 14, 15, 16
ACCEPTED, REJECTED, ACTIVE, EXPIRED, CLEARED = 0, 1, 2, 3, 4
APPLIER_NONE, APPLIER_BUS, APPLIER_PLANT = 0, 1, 2


def crc8_p11(data: bytes) -> int:
    """CRC-8 SAE J1850 as AUTOSAR E2E Profile 11 (poly 0x1D, init 0, no final XOR)."""
    crc = 0x00
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def e2e_ok(data_id: int, data: bytes) -> bool:
    return len(data) >= 2 and data[0] == crc8_p11(bytes([data_id & 0xFF, 0x00]) + bytes(data[1:]))


def e2e_protect(data_id: int, payload: bytearray, counter: int) -> bytes:
    payload[1] = (counter & 0x0F) | (((data_id >> 8) & 0x0F) << 4)
    payload[0] = crc8_p11(bytes([data_id & 0xFF, 0x00]) + bytes(payload[1:]))
    return bytes(payload)


class Proc:
    def __init__(self, name: str, argv: list[str], log: pathlib.Path, ready: str, timeout: float = 30.0):
        self.name, self.argv, self.log = name, argv, log
        self.logf = open(log, "a")
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=self.logf, text=True)
        self.ready_line = ""
        deadline = time.time() + timeout
        while time.time() < deadline:
            line = self.p.stdout.readline()
            if not line:
                break
            if ready in line:
                self.ready_line = line.strip()
                break
        if not self.ready_line:
            self.p.kill()
            raise RuntimeError(f"{name} did not start: {log.read_text()[-2000:]}")
        # Keep draining stdout so that the child never blocks on a full pipe.
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self):
        for _ in self.p.stdout:
            pass

    def alive(self) -> bool:
        return self.p.poll() is None

    def signal(self, sig):
        if self.alive():
            self.p.send_signal(sig)

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.alive():
            self.p.send_signal(signal.SIGCONT)
            self.p.terminate()
        try:
            return self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            return self.p.wait(5)


class Rig:
    """Hub + EMS + plant in real time, with a monitor of every frame."""

    def __init__(self, aea_bin, dbc_path, out: pathlib.Path, until_s: float, bitrate: int = 500_000,
                 rt_priority: int = 50):
        self.aea, self.out, self.until_s = str(aea_bin), out, until_s
        self.bitrate, self.rt_priority = bitrate, rt_priority
        self.db = cantools.database.load_file(str(dbc_path))
        self.frames: list[tuple[float, int, bytes]] = []
        self.times: list[float] = []
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.shm = f"faults{os.getpid()}_{int(time.time() * 1000) % 100000}"
        self.seq = 0
        self.unexpected_exits: list[str] = []
        out.mkdir(parents=True, exist_ok=True)
        self._msgs = {m.frame_id: m for m in self.db.messages}
        self._cache: dict[int, dict] = {}

    # --- processes -------------------------------------------------------------
    def _rt(self, cpu: int) -> list[str]:
        return ["--rt-priority", str(self.rt_priority), "--cpu", str(cpu)]

    def start(self):
        self.t0 = time.time()
        hub_argv = [self.aea, "hub", "--listen", "127.0.0.1:0", "--record", str(self.out / "can.log"),
                    "--stats-json", str(self.out / "hub.json")]
        if self.bitrate:
            hub_argv += ["--bitrate", str(self.bitrate)]
        self.hub = Proc("hub", hub_argv, self.out / "hub.log", "aea hub: listening on ")
        m = re.search(r"listening on ([0-9.]+):(\d+)", self.hub.ready_line)
        self.host, self.port = m.group(1), int(m.group(2))
        self.url = f"socketcand://{self.host}:{self.port}/vcan0"
        self.monitor = can.Bus(interface="socketcand", host=self.host, port=self.port, channel="vcan0")
        self.sender = can.Bus(interface="socketcand", host=self.host, port=self.port, channel="vcan0")
        self.mon_thread = threading.Thread(target=self._watch, daemon=True)
        self.mon_thread.start()
        # The sender reads too (and discards), so that the hub never drops frames for it.
        threading.Thread(target=self._discard, daemon=True).start()
        self.start_ems()
        self.start_plant()

    def start_ems(self):
        self.ems = Proc("ems", [self.aea, "ems", str(SCENARIO), "--can", self.url, "--shm", self.shm,
                                "--mode", "realtime", "--out", str(self.out), *self._rt(0)],
                        self.out / "ems.log", "aea ems: ready")

    def start_plant(self):
        self.plant = Proc("plant", [self.aea, "plant", str(SCENARIO), "--can", self.url, "--shm", self.shm,
                                    "--mode", "realtime", "--init", "trim", "--until", str(self.until_s),
                                    "--out", str(self.out), *self._rt(1)],
                          self.out / "plant.log", "aea plant: ready")

    def _watch(self):
        while not self._stop.is_set():
            try:
                msg = self.monitor.recv(0.2)
            except Exception:  # the hub went away at shutdown
                break
            if msg is not None:
                with self.lock:
                    t = msg.timestamp
                    if self.times and t < self.times[-1]:
                        t = self.times[-1]  # keep the index sorted
                    self.frames.append((t, msg.arbitration_id, bytes(msg.data)))
                    self.times.append(t)

    def _discard(self):
        while not self._stop.is_set():
            try:
                self.sender.recv(0.2)
            except Exception:
                break

    def stop(self) -> dict:
        """Stops everything; returns the recorder check (can.log lines vs hub count)."""
        self._stop.set()
        codes = {}
        for p in [self.plant, self.ems]:
            codes[p.name] = p.stop()
        time.sleep(0.3)
        for b in (self.monitor, self.sender):
            try:
                b.shutdown()
            except Exception:
                pass
        codes["hub"] = self.hub.stop()
        hub = json.loads((self.out / "hub.json").read_text())
        with open(self.out / "can.log") as f:
            lines = sum(1 for _ in f)
        return {"codes": codes, "hub_frames": hub["frames"], "recorded": hub.get("recorded_frames"),
                "can_log_lines": lines, "tap_drops": hub["tap_drops"], "faults": hub.get("faults"),
                "client_drops": hub.get("client_drops")}

    # --- time and frames -------------------------------------------------------
    def now(self) -> float:
        return time.time()

    def rel(self, t: float | None) -> float | None:
        return None if t is None else t - self.t0

    def sleep_until(self, t: float):
        while True:
            d = t - time.time()
            if d <= 0:
                return
            time.sleep(min(d, 0.05))

    def snapshot(self, t_from: float = 0.0, t_to: float = float("inf")) -> list[tuple[float, int, bytes]]:
        with self.lock:
            i = bisect.bisect_left(self.times, t_from)
            j = bisect.bisect_left(self.times, t_to)
            return self.frames[i:j]

    def decoded(self, name: str, t_from: float, t_to: float, e2e_only: bool = True):
        """(t, signals) of every frame of message `name` in [t_from, t_to); with
        `e2e_only`, frames that fail their E2E check are left out (not what the node sent)."""
        msg = self.db.get_message_by_name(name)
        data_id = _e2e_id(self.db, msg)
        out = []
        for t, fid, data in self.snapshot(t_from, t_to):
            if fid != msg.frame_id:
                continue
            if e2e_only and data_id and not e2e_ok(data_id, data):
                continue
            try:
                out.append((t, msg.decode(data, decode_choices=False)))
            except Exception:
                continue
        return out

    def first(self, name: str, pred, t_from: float, t_to: float, e2e_only: bool = True):
        for t, d in self.decoded(name, t_from, t_to, e2e_only):
            if pred(d):
                return t
        return None

    def last(self, name: str, pred, t_from: float, t_to: float, e2e_only: bool = True):
        r = None
        for t, d in self.decoded(name, t_from, t_to, e2e_only):
            if pred(d):
                r = t
        return r

    def gap(self, frame_id: int, t_from: float, t_to: float, longer_than: float):
        """Start of the first silence of `frame_id` longer than `longer_than` s in the window."""
        ts = [t for t, fid, _ in self.snapshot(t_from, t_to) if fid == frame_id]
        prev = t_from
        for t in ts + [t_to]:
            if t - prev > longer_than:
                return prev + longer_than
            prev = t
        return None

    # --- fault insertion -------------------------------------------------------
    def fault(self, kind: int, can_id: int = 0, target: int = 0, param: int = 0, duration_s: float = 0.0) -> int:
        """Sends one TEST_FaultCmd; returns its FaultSeq."""
        self.seq = self.seq % 250 + 1
        msg = self.db.get_message_by_name("TEST_FaultCmd")
        data = msg.encode({"FaultSeq": self.seq, "FaultKind": kind, "FaultCanId": can_id, "FaultTarget": target,
                           "FaultParam": param, "FaultDuration": duration_s})
        self.sender.send(can.Message(arbitration_id=0x7D0, data=data, is_extended_id=False))
        return self.seq

    def clear(self, seq: int = 255) -> int:
        return self.fault(CLEAR, target=seq)

    def acks(self, seq: int, t_from: float):
        """(t, status, applier) of every FIU_FaultAck of `seq` since `t_from`."""
        out = []
        for t, fid, data in self.snapshot(t_from):
            if fid == 0x7D1 and len(data) >= 3 and data[0] == seq:
                out.append((t, data[1] >> 5, data[2] & 0x0F))
        return out

    def wait_ack(self, seq: int, t_from: float, timeout: float = 1.0):
        deadline = time.time() + timeout
        while time.time() < deadline:
            a = self.acks(seq, t_from)
            if a:
                return a[0]
            time.sleep(0.01)
        return None

    def send_raw(self, frame_id: int, data: bytes):
        self.sender.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def last_frame(self, frame_id: int):
        for t, fid, data in reversed(self.snapshot()):
            if fid == frame_id:
                return t, data
        return None


def _e2e_id(db, msg) -> int:
    try:
        return int(msg.dbc.attributes["E2EDataId"].value)
    except (KeyError, AttributeError, TypeError):
        return 0


def candump_slice(can_log: pathlib.Path, t_from: float, t_to: float, dst: pathlib.Path):
    """The lines of a candump -l log stamped within [t_from, t_to] (wall time in real time)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    with open(can_log) as src, open(dst, "w") as out:
        for line in src:
            try:
                t = float(line[1:line.index(")")])
            except ValueError:
                continue
            if t_from <= t <= t_to:
                out.write(line)
