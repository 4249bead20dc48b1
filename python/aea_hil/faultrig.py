"""The rig as a test engineer drives it for fault insertion: hub, EMS and plant as separate
real-time processes started by `aea run --mode realtime` (`aea_hil.process.AeaRun`: its
launch arguments are the only ones; node faults go to the pids of its rig.json, restarts through
`restart NAME` on its stdin), a python-can monitor recording every frame of the bus, and a
python-can sender for the fault-insertion
frames of `aea.dbc` (`TEST_FaultCmd`, answered by `FIU_FaultAck`; ids and value tables
from the DBC through `contract`).

Times are wall-clock seconds (`time.time()`, the same clock as the hub's frame stamps
in real time), reported relative to the rig's start.

vcan mode (`Rig(..., can_iface="vcan0")`, for a kernel with vcan: the throw-away VM of
`scripts/vm/`): no hub (`aea run --can socketcan:IFACE`, its files in `OUT/run/`); EMS and
plant on `socketcan:IFACE`, the monitor and the sender
python-can `interface="socketcan"` (the monitor in a process of its own, `MONITOR_CHILD`,
optionally with kernel filters, `monitor_ids`). The monitor's frame stamps are then the
kernel's receive stamps (`SO_TIMESTAMPNS`, `CLOCK_REALTIME`: the same clock as
`time.time()`), so a monitor that lags behind the bus still dates every frame right;
`snapshot`, `decoded` and `wait_ack` wait until the monitor has read up to the end of
the window asked for (an ack counts when its stamp is within the timeout). The recorder
is the monitor itself: it writes `can.log` (candump `-l`) at `stop()`; the recorder check
compares what it read with what the kernel delivered to its socket (`tx_packets` of the
interface without filters, the `matches` of its filters in /proc/net/can/rcvlist_fil
with them) and reads the socket's drop counter (SO_RXQ_OVFL). There is no
fault-insertion unit on a kernel bus: the bus kinds of `TEST_FaultCmd` are nobody's to
apply (the hub's FIU applies them).
"""

from __future__ import annotations

import bisect
import json
import os
import pathlib
import re
import struct
import subprocess
import sys
import threading
import time

import can

from . import contract
from .contract import FaultKind
from .e2e import e2e_ok
from .process import AeaRun, RigRunError

# The scenario a rig runs unless it is given one (relative to the working directory: a
# checkout's root; hil_tests sets the checkout's own).
SCENARIO = pathlib.Path("scenarios") / "paper.toml"

# A filter no frame of the rig matches (an extended id nobody sends): a socket that only sends.
_NOTHING = [{"can_id": 0x1FFFFFFF, "can_mask": 0x1FFFFFFF, "extended": True}]


def iface_tx_packets(iface: str) -> int:
    return int(pathlib.Path(f"/sys/class/net/{iface}/statistics/tx_packets").read_text())


def _filter_matches(iface: str) -> int | None:
    """Frames the kernel delivered to the monitor's filters (standard-id filters, mask
    0x7FF: the rig's nodes set none, the sender's is an extended one)."""
    try:
        text = pathlib.Path("/proc/net/can/rcvlist_fil").read_text()
    except OSError:
        return None
    n = 0
    for line in text.splitlines():
        f = line.split()
        if len(f) >= 6 and f[0] == iface and f[2].lower() == "800007ff":
            n += int(f[5])
    return n


# One monitor record: stamp, id (0xFFFFFFFF: "bus silent since stamp"), dlc, data, the
# socket's drop counter.
_REC = struct.Struct("=dIB3x8sI")

# The monitor in vcan mode, a process of its own: python-can's socketcan bus (bind, kernel
# filters, SO_TIMESTAMPNS), its socket read as python-can's `capture_message` does, plus the
# socket's drop counter (SO_RXQ_OVFL); records go to the rig in batches (every 64 frames
# or 10 ms). Under software emulation `Bus.recv` costs ~1 ms of CPU a frame (~10x this
# loop), and a reader thread inside the test process starves whenever the criteria
# compute (the GIL): the bus is ~1400 frames/s.
MONITOR_CHILD = r"""
import os, socket, struct, sys, time
import can
iface, ids = sys.argv[1], [int(x) for x in sys.argv[2].split(",") if x]
filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids] or None
bus = can.Bus(interface="socketcan", channel=iface, can_filters=filters)
sock = bus.socket
for opt in (getattr(socket, "SO_RCVBUFFORCE", 33), socket.SO_RCVBUF):
    try:
        sock.setsockopt(socket.SOL_SOCKET, opt, 64 << 20)
        break
    except OSError:
        pass
SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40)
sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
sock.settimeout(0.1)
rec = struct.Struct("=dIB3x8sI").pack
ts, u32 = struct.Struct("@ll").unpack_from, struct.Struct("=I").unpack_from
head = struct.Struct("=IB").unpack_from
os.write(1, b"R")
buf, last, drops = [], time.monotonic(), 0
while True:
    try:
        cf, anc, _, _ = sock.recvmsg(72, 128)
    except socket.timeout:
        buf.append(rec(time.time() - 0.1, 0xFFFFFFFF, 0, b"", drops))
        os.write(1, b"".join(buf))
        buf.clear()
        continue
    can_id, dlc = head(cf)
    if can_id & 0xE0000000:
        continue
    t = None
    for level, kind, data in anc:
        if level == socket.SOL_SOCKET and kind == 35:  # SO_TIMESTAMPNS
            sec, ns = ts(data)
            t = sec + ns * 1e-9
        elif level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL:
            drops = u32(data)[0]
    buf.append(rec(t if t is not None else time.time(), can_id, dlc, cf[8:8 + dlc], drops))
    now = time.monotonic()
    if len(buf) >= 64 or now - last > 0.01:
        os.write(1, b"".join(buf))
        buf.clear()
        last = now
"""


class Rig:
    """Hub + EMS + plant in real time, with a monitor of every frame (vcan mode, `can_iface`:
    EMS + plant on a kernel CAN interface, no hub)."""

    def __init__(self, aea_bin, out: pathlib.Path, until_s: float, bitrate: int = 500_000,
                 rt_priority: int = 50, can_iface: str | None = None, cpus: tuple[int, int] | None = (0, 1),
                 monitor_ids: list[int] | None = None, scenario: pathlib.Path | str | None = None,
                 keep_s: float | None = None):
        self.aea, self.out, self.until_s = str(aea_bin), out, until_s
        # None: the module's SCENARIO at start (hil_tests sets it to its checkout's).
        self.scenario = scenario
        # The monitor keeps the frames of the last `keep_s` wall seconds only (None: every
        # frame of the run): a rig of an hour carries ~4.5 million frames.
        self.keep_s = keep_s
        self._pruned_at = 0.0
        self.stop_timeout_s = 180.0  # for `aea run` to write its files after `stop`
        self.bitrate, self.rt_priority = bitrate, rt_priority
        self.iface, self.cpus, self.monitor_ids = can_iface, cpus, monitor_ids
        self.run: AeaRun | None = None  # the rig's processes, through `aea run`
        self.latest = 0.0  # newest frame stamp the monitor has read
        self.idle_since = None  # wall time from which the monitor found the bus silent
        self.max_lag = 0.0  # the monitor's worst read delay behind a frame's stamp, s (vcan mode)
        self.by_id: dict[int, tuple[list[float], list]] = {}  # vcan mode: (times, frames) per id
        self._peeks: dict[int, can.BusABC] = {}  # vcan mode: one filtered socket per peeked id
        self.db = contract.DB
        self.frames: list[tuple[float, int, bytes]] = []
        self.times: list[float] = []
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.seq = 0
        self.notes: list[str] = []  # what the current case's checks measured (for the table)
        self.case_info: dict = {}  # what the current case's injection left for its checks
        # Wall seconds per simulated second the criteria allow for the rig's own latencies
        # (1 on the host; test_faults_socketcan raises it under the VM's emulation).
        self.time_scale = 1.0
        out.mkdir(parents=True, exist_ok=True)
        self._cache: dict[int, dict] = {}

    # --- processes -------------------------------------------------------------
    def _aea_run(self, out: pathlib.Path, can_url: str | None = None) -> AeaRun:
        return AeaRun(self.aea, out, scenario=self.scenario or SCENARIO, mode="realtime", until_s=self.until_s, init="trim",
                      keep_going=True, can=can_url, bitrate=None if can_url else self.bitrate,
                      rt_priority=self.rt_priority, cpus=self.cpus)

    def start(self):
        """`aea run` starts hub, EMS and plant; the monitor and the sender join its bus."""
        self.t0 = time.time()
        if self.iface:
            return self._start_socketcan()
        self.run = self._aea_run(self.out)
        self.url = self.run.start()
        m = re.fullmatch(r"socketcand://([0-9.]+):(\d+)/(\S+)", self.url)
        if m is None:
            raise RigRunError(f"aea run's bus {self.url} is not a socketcand address")
        self.host, self.port, channel = m.group(1), int(m.group(2)), m.group(3)
        self.monitor = can.Bus(interface="socketcand", host=self.host, port=self.port, channel=channel)
        self.sender = can.Bus(interface="socketcand", host=self.host, port=self.port, channel=channel)
        self.mon_thread = threading.Thread(target=self._watch, daemon=True)
        self.mon_thread.start()
        # The sender reads too (and discards), so that the hub never drops frames for it.
        threading.Thread(target=self._discard, daemon=True).start()

    def _start_socketcan(self):
        self.url = f"socketcan:{self.iface}"
        ids = ",".join(str(i) for i in sorted(set(self.monitor_ids or [])))
        # The monitor: a python-can socketcan bus in its own process (see MONITOR_CHILD).
        self.mon = subprocess.Popen([sys.executable, "-c", MONITOR_CHILD, self.iface, ids],
                                    stdout=subprocess.PIPE, stderr=open(self.out / "monitor.log", "a"))
        if self.mon.stdout.read(1) != b"R":
            raise RuntimeError(f"the monitor did not start: {(self.out / 'monitor.log').read_text()[-2000:]}")
        self.sender = can.Bus(interface="socketcan", channel=self.iface, can_filters=_NOTHING)
        # Nothing else sends on this bus: the count of frames it carries starts here.
        self.tx0 = iface_tx_packets(self.iface)
        self.kernel_drops = 0
        self.mon_thread = threading.Thread(target=self._watch_socketcan, daemon=True)
        self.mon_thread.start()
        # aea run's own files (and its can.log, from its client of the bus) apart from the
        # monitor's can.log.
        self.run = self._aea_run(self.out / "run", self.url)
        self.run.start()

    def _watch_socketcan(self):
        """Takes the monitor process's records off its pipe, in bulk."""
        fd = self.mon.stdout.fileno()
        size = _REC.size
        frames, times, lock, by_id = self.frames, self.times, self.lock, self.by_id
        rest = b""
        while True:
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                break
            chunk = rest + chunk
            n = len(chunk) // size * size
            rest = chunk[n:]
            recs = list(_REC.iter_unpack(chunk[:n]))
            if not recs:
                continue
            with lock:
                for t, can_id, dlc, data, drops in recs:
                    if can_id == 0xFFFFFFFF:  # the child's "bus silent since t"
                        self.idle_since = t
                        continue
                    if times and t < times[-1]:
                        t = times[-1]  # keep the index sorted
                    f = (t, can_id, data[:dlc])
                    frames.append(f)
                    times.append(t)
                    ix = by_id.get(can_id)
                    if ix is None:
                        ix = by_id[can_id] = ([], [])
                    ix[0].append(t)
                    ix[1].append(f)
                    self.latest = t
                    self.idle_since = None
                    self.kernel_drops = drops
            lag = time.time() - self.latest
            if lag > self.max_lag and self.idle_since is None:
                self.max_lag = lag

    # --- node faults: what a test does to the rig's processes ------------------------
    def signal_node(self, name: str, sig):
        """Sends `sig` (SIGSTOP, SIGCONT, ...) to the node `name` ("ems" or "plant")."""
        self.run.signal(name, sig)

    def kill_node(self, name: str):
        """SIGKILL to the node, and waits for it to be gone."""
        self.run.kill(name)

    def stop_node(self, name: str):
        """SIGTERM to the node (its orderly stop), and waits for it."""
        self.run.terminate(name)

    def restart_node(self, name: str):
        """`restart NAME` on aea run's stdin: the node again, with its own launch arguments."""
        self.run.restart(name)

    def exited(self) -> list[str]:
        """The rig's processes that are not running (a case that leaves one dead fails)."""
        if not self.run.alive():
            return [f"aea run exited with {self.run.p.returncode}"]
        return [f"{name} (pid {self.run.pid(name)}) not running" for name in self.run.info["processes"]
                if not self.run.node_alive(name)]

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
                    if self.keep_s is not None and t - self._pruned_at > 10.0:
                        self._prune(t - self.keep_s)

    def _prune(self, t_from: float):
        """Forgets the frames stamped before `t_from` (under the lock; see `keep_s`)."""
        i = bisect.bisect_left(self.times, t_from)
        del self.frames[:i]
        del self.times[:i]
        self._pruned_at = t_from + (self.keep_s or 0.0)

    def _discard(self):
        while not self._stop.is_set():
            try:
                self.sender.recv(0.2)
            except Exception:
                break

    def stop(self) -> dict:
        """Stops the run (`stop` on aea run's stdin); returns the recorder check (can.log lines
        vs the hub's count) and how the run and its nodes ended."""
        if self.iface:
            return self._stop_socketcan()
        self._stop.set()
        codes = {"run": self.run.stop(self.stop_timeout_s)}
        for b in (self.monitor, self.sender):
            try:
                b.shutdown()
            except Exception:
                pass
        hub = json.loads((self.out / "hub.json").read_text())
        with open(self.out / "can.log") as f:
            lines = sum(1 for _ in f)
        return {"codes": codes, "node_exits": self.run.node_exits(), "hub_frames": hub["frames"],
                "recorded": hub.get("recorded_frames"), "can_log_lines": lines, "tap_drops": hub["tap_drops"],
                "faults": hub.get("faults"), "client_drops": hub.get("client_drops")}

    def _stop_socketcan(self) -> dict:
        """Stops the nodes, lets the monitor read the rest of the bus, writes can.log from what
        it read. The recorder check: frames read == frames the kernel delivered to the monitor's
        socket (all the interface carried, `tx_packets`, without filters; the `matches` of its
        filters in /proc/net/can/rcvlist_fil with them), and no frame dropped by the socket
        (SO_RXQ_OVFL)."""
        codes = {"run": self.run.stop()}
        for b in [self.sender, *self._peeks.values()]:
            try:
                b.shutdown()
            except Exception:
                pass
        carried = iface_tx_packets(self.iface) - self.tx0
        delivered = carried if not self.monitor_ids else None
        deadline = time.time() + 60.0
        while time.time() < deadline:
            if self.monitor_ids:
                delivered = _filter_matches(self.iface)
            with self.lock:
                n = len(self.frames)
            if delivered is not None and n >= delivered and self.idle_since is not None:
                break
            time.sleep(0.1)
        self.mon.terminate()
        try:
            self.mon.wait(10)
        except subprocess.TimeoutExpired:
            self.mon.kill()
            self.mon.wait(5)
        self.mon_thread.join(5.0)
        with self.lock:
            frames = list(self.frames)
        with open(self.out / "can.log", "w") as f:
            for t, fid, data in frames:
                f.write(f"({t:.6f}) {self.iface} {fid:03X}#{data.hex().upper()}\n")
        with open(self.out / "can.log") as f:
            lines = sum(1 for _ in f)
        return {"mode": "socketcan", "iface": self.iface, "codes": codes, "node_exits": self.run.node_exits(),
                "bus_frames": carried,
                "delivered": delivered, "monitor_frames": len(frames), "kernel_drops": self.kernel_drops,
                "filtered": bool(self.monitor_ids), "can_log_lines": lines,
                "monitor_max_lag_s": round(self.max_lag, 3)}

    # --- time and frames -------------------------------------------------------
    def now(self) -> float:
        return time.time()

    def _caught_up(self, t: float, timeout: float = 5.0, early=None):
        """vcan mode: waits until the monitor has read every frame stamped before `t` (or
        has found the bus silent since `t`); `t` may be in the future (up to `timeout`);
        `early()` true ends the wait at once."""
        deadline = time.time() + timeout
        while self.latest < t:
            idle = self.idle_since
            now = time.time()
            if (idle is not None and idle >= t) or now >= deadline or (early is not None and early()):
                return
            time.sleep(0.005)

    def rel(self, t: float | None) -> float | None:
        return None if t is None else t - self.t0

    def sleep_until(self, t: float):
        while True:
            d = t - time.time()
            if d <= 0:
                return
            time.sleep(min(d, 0.05))

    def snapshot(self, t_from: float = 0.0, t_to: float = float("inf")) -> list[tuple[float, int, bytes]]:
        if self.iface and t_to != float("inf"):
            self._caught_up(min(t_to, time.time()))
        with self.lock:
            i = bisect.bisect_left(self.times, t_from)
            j = bisect.bisect_left(self.times, t_to)
            return self.frames[i:j]

    def decoded(self, name: str, t_from: float, t_to: float, e2e_only: bool = True):
        """(t, signals) of every frame of message `name` in [t_from, t_to); with
        `e2e_only`, frames that fail their E2E check are left out (not what the node sent)."""
        msg = contract.message(name)
        data_id = contract.e2e_data_id(name)
        if self.iface:
            return self._decoded_cached(msg, data_id, t_from, t_to, e2e_only)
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

    def _decoded_cached(self, msg, data_id, t_from, t_to, e2e_only):
        """`decoded` with the E2E check and the decoding of each distinct payload done once
        (vcan mode: python under software emulation is ~20x slower, and the criteria decode
        the same windows many times; payloads repeat every 16 counter values)."""
        cache = self._cache.setdefault(msg.frame_id, {})
        out = []
        for t, fid, data in self.id_window(msg.frame_id, t_from, t_to):
            hit = cache.get(data)
            if hit is None:
                try:
                    dec = msg.decode(data, decode_choices=False)
                except Exception:
                    dec = None
                hit = cache[data] = (bool(data_id) and not e2e_ok(data_id, data), dec)
            bad_e2e, dec = hit
            if dec is None or (e2e_only and bad_e2e):
                continue
            out.append((t, dec))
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

    def id_window(self, frame_id: int, t_from: float = 0.0, t_to: float = float("inf")):
        """vcan mode: the frames of one id in [t_from, t_to), from the per-id index."""
        if t_to != float("inf"):
            self._caught_up(min(t_to, time.time()))
        with self.lock:
            ix = self.by_id.get(frame_id)
            if ix is None:
                return []
            i = bisect.bisect_left(ix[0], t_from)
            j = bisect.bisect_left(ix[0], t_to)
            return ix[1][i:j]

    def gap(self, frame_id: int, t_from: float, t_to: float, longer_than: float):
        """Start of the first silence of `frame_id` longer than `longer_than` s in the window."""
        if self.iface:
            ts = [t for t, _, _ in self.id_window(frame_id, t_from, t_to)]
        else:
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
        msg = contract.message("TEST_FaultCmd")
        data = msg.encode({"FaultSeq": self.seq, "FaultKind": int(kind), "FaultCanId": can_id,
                           "FaultTarget": int(target), "FaultParam": param, "FaultDuration": duration_s})
        self.sender.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))
        return self.seq

    def clear(self, seq: int = contract.TARGET_ALL) -> int:
        return self.fault(FaultKind.CLEAR, target=seq)

    def acks(self, seq: int, t_from: float):
        """(t, status, applier) of every FIU_FaultAck of `seq` since `t_from`."""
        msg = contract.message("FIU_FaultAck")
        out = []
        for t, fid, data in (self.id_window(msg.frame_id, t_from) if self.iface else self.snapshot(t_from)):
            if fid != msg.frame_id or len(data) != msg.length:
                continue
            d = msg.decode(data, decode_choices=False)
            if d["FaultSeq"] == seq:
                out.append((t, contract.AckStatus(d["FaultAckStatus"]), contract.Applier(d["FaultApplier"])))
        return out

    def wait_ack(self, seq: int, t_from: float, timeout: float = 1.0):
        deadline = time.time() + timeout
        if self.iface:  # judged on the kernel stamps, whenever the monitor reads them
            self._caught_up(deadline, timeout=timeout + 10.0, early=lambda: self.acks(seq, t_from))
            a = [x for x in self.acks(seq, t_from) if x[0] <= deadline]
            return a[0] if a else None
        while time.time() < deadline:
            a = self.acks(seq, t_from)
            if a:
                return a[0]
            time.sleep(0.01)
        return None

    def _peek(self, frame_id: int):
        """vcan mode: the newest frame of `frame_id` as the bus has it now, read from a
        socket of its own with a kernel filter on that id (not through the monitor: under
        load the monitor can lag by a second, and a spoofer that reads a stale E2E counter
        sends, modulo 15, a counter ahead of the receiver's about 1 time in 5, which
        Profile 11 accepts by design: the case is a *repeated* counter)."""
        peek = self._peeks.get(frame_id)
        if peek is None:
            peek = can.Bus(interface="socketcan", channel=self.iface,
                           can_filters=[{"can_id": frame_id, "can_mask": 0x7FF, "extended": False}])
            self._peeks[frame_id] = peek
        newest = None
        while (m := peek.recv(timeout=0.0)) is not None:
            newest = m
        if newest is None:
            newest = peek.recv(timeout=0.5)
        return None if newest is None else (newest.timestamp, bytes(newest.data))

    def send_raw(self, frame_id: int, data: bytes):
        self.sender.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def last_frame(self, frame_id: int):
        if self.iface:
            return self._peek(frame_id)
        # Scanned from the newest frame under the lock, without copying the record (a copy
        # of every frame per call starves the monitor thread of a spoofer's 100 Hz loop).
        with self.lock:
            for i in range(len(self.frames) - 1, -1, -1):
                t, fid, data = self.frames[i]
                if fid == frame_id:
                    return t, data
        return None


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
