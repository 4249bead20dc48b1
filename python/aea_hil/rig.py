"""The rig as a test engineer drives it: `aea run` (hub, EMS and plant as processes) as a
context manager, joined on its bus with python-can, faults injected by name, waits on
decoded signals, and the run's files once it is over:

    with aea_hil.Rig("scenarios/paper.toml", mode="realtime", out="runs/gen_fail") as rig:
        rig.inject("gen_fail", duration_s=0.5)
        rig.wait_for("EMS_Status.DegradedGen", timeout_s=1, value=1)
    assert rig.summary()["critical_loads_shed"] == 0

On entry `aea run` starts (its `--listen 127.0.0.1:0` hub: the bus address is its first
stdout line and `rig.json`); on exit `stop` goes to its standard input, the run ends as on
SIGTERM and leaves every file in `rig.run_dir`. `Rig.join(run_dir)` joins a rig that
someone else started, from its `rig.json`, and leaves it running on exit.

Times are the bus's frame stamps (the hub's wall clock, seconds since the epoch, the same
clock as `time.time()`), in lock-step too: a lock-step rig runs as fast as it can, several
times faster than real time, so a timeout of one wall second spans several simulated ones
there. Ids, fault kinds and value tables come from aea.dbc (`aea_hil.contract`).
"""

from __future__ import annotations

import bisect
import csv
import json
import logging
import os
import pathlib
import random
import re
import signal as _signal
import tempfile
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import can

from . import aea_binary, contract
from .contract import AckStatus, Applier, FaultKind
from .process import AeaRun, RigRunError, _alive


class InjectError(AssertionError):
    """`Rig.inject`: the fault insertion unit did not acknowledge the fault, or refused it."""


class WaitForError(AssertionError):
    """`Rig.wait_for`: no frame with the value asked for within the timeout."""


class RigJoinError(RuntimeError):
    """`Rig.join`: the run directory names no rig that is running."""


@dataclass(frozen=True)
class Injection:
    """One `TEST_FaultCmd` and its acknowledgement (`FIU_FaultAck` of the same `seq`)."""

    seq: int
    kind: FaultKind
    t_sent_s: float  # bus clock
    t_ack_s: float | None  # bus clock; None if not waited for
    status: AckStatus | None
    applier: Applier | None


@dataclass(frozen=True)
class Sample:
    """The first frame that satisfied a `wait_for`: its stamp, the signal's value (raw
    number; the value table's name in `choice` where the DBC has one) and the whole frame."""

    t_s: float  # bus clock
    value: float
    choice: str | None
    signals: dict


# python-can's socketcand interface logs a warning for every TCP read that ends inside a
# frame ("Got incomplete message"), which is an ordinary TCP stream at a few thousand frames
# per second and not a fault: quietened unless the application set that logger's level.
_SOCKETCAND_LOG = logging.getLogger("can.interfaces.socketcand.socketcand")
if _SOCKETCAND_LOG.level == logging.NOTSET:
    _SOCKETCAND_LOG.setLevel(logging.ERROR)

_SOCKETCAND = re.compile(r"socketcand://([^:/]+):(\d+)/(\S+)")


class Rig:
    """`aea run` with test equipment on its bus. `scenario`: a scenario file (None: aea run's
    default); `mode`: "realtime" or "lockstep"; `out`: the run directory (None: a new
    temporary directory, kept); `aea`: the `aea` binary (None: `$AEA`, else the PATH);
    `init`: "trim" (default: the test starts at once) or "settle" (the paper's 150 s
    sequence); `until_s`, `keep_going`, `rt_priority`, `cpus`, `bitrate`, `args`: as
    `aea run`'s options (`aea_hil.process.AeaRun`)."""

    def __init__(self, scenario: str | os.PathLike | None = None, mode: str = "realtime",
                 out: str | os.PathLike | None = None, aea: str | os.PathLike | None = None, *,
                 until_s: float | None = None, init: str | None = "trim", keep_going: bool = False,
                 rt_priority: int | None = None, cpus: tuple[int, int] | None = None,
                 bitrate: int | None = None, args: tuple = (), start_timeout_s: float = 120.0):
        if scenario is not None and not pathlib.Path(scenario).is_file():
            raise FileNotFoundError(f"{scenario}: no such scenario file")
        self.run_dir = pathlib.Path(out) if out is not None else pathlib.Path(tempfile.mkdtemp(prefix="aea-rig-"))
        self.mode = mode
        self.process: AeaRun | None = AeaRun(
            aea if aea is not None else aea_binary(), self.run_dir, scenario=scenario, mode=mode, until_s=until_s,
            init=init, keep_going=keep_going, rt_priority=rt_priority, cpus=cpus, bitrate=bitrate, args=args)
        self.start_timeout_s = start_timeout_s
        self._init_bus_state({})

    def _init_bus_state(self, info: dict):
        self._info = info
        self.frames: list[tuple[float, int, bytes]] = []  # (t, id, data) of every frame read
        self._times: list[float] = []
        self._new = threading.Condition()
        self._stop = threading.Event()
        self._seq = 0
        self._last_inject_t: float | None = None
        self._buses: list[can.BusABC] = []
        self._threads: list[threading.Thread] = []
        self.exit_status: int | None = None

    # --- life cycle ------------------------------------------------------------------
    @classmethod
    def join(cls, run_dir: str | os.PathLike) -> Rig:
        """The rig running in `run_dir` (someone else's `aea run`), joined from its rig.json;
        leaving the `with` block leaves that rig running."""
        run_dir = pathlib.Path(run_dir)
        path = run_dir / "rig.json"
        try:
            info = json.loads(path.read_text())
        except OSError as e:
            raise RigJoinError(f"{path}: {e.strerror} (is aea run running with --out {run_dir}?)") from None
        except ValueError as e:
            raise RigJoinError(f"{path}: not JSON ({e})") from None
        if info.get("schema_version") != 1:
            raise RigJoinError(f"{path}: schema_version {info.get('schema_version')!r}, expected 1")
        pid = info.get("supervisor_pid")
        if not isinstance(pid, int) or not _alive(pid):
            raise RigJoinError(f"{path}: supervisor_pid {pid!r} is not running (that run has ended)")
        rig = cls.__new__(cls)
        rig.run_dir, rig.mode, rig.process = run_dir, info.get("mode"), None
        rig._init_bus_state(info)
        # The FIU keys active faults by FaultSeq (a command with the seq of an active fault
        # replaces it): a joined client starts its numbering at a random place, so that its
        # faults and those of the rig's owner seldom share a seq.
        rig._seq = random.randrange(250)
        rig._connect(info.get("can_url"))
        return rig

    def start(self) -> Rig:
        """Starts `aea run` (if this Rig owns it), waits for `rig ready`, joins the bus."""
        if self.process is not None and self.process.p is None:
            self.process.start(self.start_timeout_s)
            try:
                self._connect(self.process.url)
            except BaseException:
                self.process.stop()
                raise
        return self

    def _connect(self, url: str):
        m = _SOCKETCAND.fullmatch(url or "")
        if m is None:
            raise RigJoinError(f"rig.json can_url {url!r}: expected socketcand://HOST:PORT/CHANNEL "
                               f"(a kernel bus is joined with python-can's socketcan interface directly)")
        host, port, channel = m.group(1), int(m.group(2)), m.group(3)
        self.url = url
        # Two clients, as on a bench: the monitor records every frame, those this Rig sends
        # included; the sender only sends (and reads, discarding, so that the hub never counts
        # drops for it).
        self._monitor = can.Bus(interface="socketcand", host=host, port=port, channel=channel)
        self._buses.append(self._monitor)
        self._sender = can.Bus(interface="socketcand", host=host, port=port, channel=channel)
        self._buses.append(self._sender)
        self._threads = [threading.Thread(target=self._watch, daemon=True, name="aea_hil-monitor"),
                         threading.Thread(target=self._discard, daemon=True, name="aea_hil-sender")]
        for t in self._threads:
            t.start()

    def _watch(self):
        while not self._stop.is_set():
            try:
                msg = self._monitor.recv(0.2)
            except Exception:  # the hub went away (end of the run)
                break
            if msg is None:
                continue
            with self._new:
                t = msg.timestamp
                if self._times and t < self._times[-1]:
                    t = self._times[-1]  # keep the index sorted
                self.frames.append((t, msg.arbitration_id, bytes(msg.data)))
                self._times.append(t)
                self._new.notify_all()
        with self._new:
            self._new.notify_all()

    def _discard(self):
        while not self._stop.is_set():
            try:
                self._sender.recv(0.2)
            except Exception:
                break

    def stop(self, timeout_s: float = 180.0) -> int | None:
        """Ends the run (`stop` on aea run's stdin) and leaves the bus; aea run's exit status
        (None for a joined rig, which keeps running)."""
        if self.process is not None and self.process.p is not None and self.exit_status is None:
            self.exit_status = self.process.stop(timeout_s)
        self._stop.set()
        for t in self._threads:
            t.join(2.0)  # each wakes within its 0.2 s recv timeout
        for b in self._buses:
            try:
                b.shutdown()
            except Exception:
                pass
        self._buses.clear()
        return self.exit_status

    def __enter__(self) -> Rig:
        return self.start()

    def __exit__(self, exc_type, exc, tb):
        status = self.stop()
        if exc_type is None and status not in (None, 0):
            raise RigRunError(f"aea run exited with {status}: {self.log_tail()}")
        return False

    @property
    def info(self) -> dict:
        """rig.json as it is now: the owned run's (updated on every `restart`), or the joined
        run's, read again (its owner may have restarted a node)."""
        if self.process is not None:
            return self.process.info
        try:
            self._info = json.loads((self.run_dir / "rig.json").read_text())
        except (OSError, ValueError):
            pass  # the last one read (the run is ending)
        return self._info

    def alive(self) -> bool:
        """The run is going on (for a joined rig: its supervisor runs)."""
        if self.process is not None:
            return self.process.alive()
        return _alive(int(self.info["supervisor_pid"]))

    def log_tail(self, n_chars: int = 1500) -> str:
        try:
            return (self.run_dir / "run.log").read_text()[-n_chars:]
        except OSError:
            return ""

    # --- the nodes -------------------------------------------------------------------
    def pid(self, name: str) -> int:
        """The pid of the rig's process `name` ("hub", "ems", "plant"), from rig.json."""
        procs = self.info.get("processes", {})
        if name not in procs:
            raise KeyError(f"rig.json: no process {name!r}; expected one of {', '.join(procs)}")
        return int(procs[name]["pid"])

    def signal(self, name: str, sig: int = _signal.SIGSTOP):
        """Sends `sig` to the rig's process `name` (SIGSTOP freezes it, SIGCONT resumes it)."""
        os.kill(self.pid(name), sig)

    # --- fault insertion ---------------------------------------------------------------
    def inject(self, fault: str, duration_s: float = 0.0, *, target: int | str = 0, param: int = 0,
               message: str | int = 0, wait_ack: bool = True, ack_timeout_s: float = 1.0) -> Injection:
        """Sends one `TEST_FaultCmd` of the fault named `fault` (its name in aea.dbc's
        FaultKind table, any case: "gen_fail", "bus_drop"); `duration_s` 0: until cleared.
        `target`: a channel name, "gen_current", "bus_voltage" or a number; `message`: the
        frames a bus fault acts on (a message name of aea.dbc, or a raw id); `param` as the
        DBC's comment of FaultParam says. Waits for the acknowledgement (`FIU_FaultAck`)
        and raises `InjectError` if none comes or the fault is refused."""
        if not self._buses:
            raise RigRunError("Rig.inject: not on the bus (use `with Rig(...) as rig:`, or rig.start())")
        kind = contract.fault_kind(fault)
        tgt = contract.fault_target(target)
        can_id = contract.frame_id(message) if isinstance(message, str) else int(message)
        msg = contract.message("TEST_FaultCmd")
        self._seq = self._seq % 250 + 1
        data = msg.encode({"FaultSeq": self._seq, "FaultKind": int(kind), "FaultCanId": can_id,
                           "FaultTarget": tgt, "FaultParam": param, "FaultDuration": duration_s}, strict=True)
        t_sent = time.time()
        self._sender.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))
        self._last_inject_t = t_sent
        if not wait_ack:
            return Injection(self._seq, kind, t_sent, None, None, None)
        ack = self._wait_ack(self._seq, t_sent - 0.05, ack_timeout_s)
        if ack is None:
            raise InjectError(f"TEST_FaultCmd {kind.name.lower()} (seq {self._seq}): no FIU_FaultAck within "
                              f"{ack_timeout_s} s")
        t_ack, status, applier = ack
        if status == AckStatus.REJECTED:
            raise InjectError(f"TEST_FaultCmd {kind.name.lower()} (seq {self._seq}, target {tgt}, param {param}): "
                              f"REJECTED by {applier.name}")
        return Injection(self._seq, kind, t_sent, t_ack, status, applier)

    def clear(self, seq: int = contract.TARGET_ALL) -> Injection:
        """Clears the fault of `seq` (default: every fault)."""
        return self.inject("clear", target=seq)

    def _wait_ack(self, seq: int, t_from: float, timeout_s: float):
        msg = contract.message("FIU_FaultAck")

        pos = [0]

        def find():
            for t, data in self._frames_of(msg.frame_id, t_from, pos):
                if len(data) != msg.length:
                    continue
                d = msg.decode(data, decode_choices=False)
                if d["FaultSeq"] == seq:
                    return t, AckStatus(d["FaultAckStatus"]), Applier(d["FaultApplier"])
            return None

        return self._until(find, time.time() + timeout_s)

    # --- the bus ---------------------------------------------------------------------
    def _frames_of(self, frame_id: int, t_from: float, pos: list[int] | None = None):
        """(t, data) of the frames of `frame_id` read since `t_from`; with `pos` (a one-item
        list), only those after the previous call with the same `pos` (a scan that resumes)."""
        with self._new:
            i = bisect.bisect_left(self._times, t_from)
            if pos is not None:
                i = max(i, pos[0])
                pos[0] = len(self.frames)
            window = self.frames[i:]
        return [(t, d) for t, fid, d in window if fid == frame_id]

    def _until(self, find: Callable[[], Any], deadline: float):
        """`find()` until it returns something or the deadline passes (woken by new frames)."""
        while True:
            r = find()
            if r is not None or time.time() >= deadline:
                return r
            with self._new:
                self._new.wait(min(0.05, max(0.0, deadline - time.time())))

    def decoded(self, name: str, t_from: float = 0.0) -> list[tuple[float, dict]]:
        """(t, signals) of every frame of message `name` read since `t_from` (raw numbers)."""
        msg = contract.message(name)
        out = []
        for t, data in self._frames_of(msg.frame_id, t_from):
            try:
                out.append((t, msg.decode(data, decode_choices=False)))
            except Exception:  # a corrupted or spoofed frame of another length
                continue
        return out

    def wait_for(self, signal: str, timeout_s: float = 1.0, value: Any = None, *,
                 since_s: float | None = None) -> Sample:
        """Waits until a frame carries `signal` ("EMS_Status.DegradedGen") with `value`: a
        number (equal within half the signal's resolution), a name of the signal's value
        table ("SHEDDING"), a predicate of the number, or None for any non-zero value.
        Frames count from `since_s` (a bus time; default: the last `inject`, else the call), as the bus
        carried them (no E2E check: a forged frame counts too). Raises
        `WaitForError` (an AssertionError) after `timeout_s`, with the last value seen."""
        msg, sig = contract.signal_path(signal)
        pred = _predicate(signal, sig, value)
        t_from = since_s if since_s is not None else (self._last_inject_t or time.time())
        seen: list = []
        pos = [0]

        def find():
            for t, data in self._frames_of(msg.frame_id, t_from, pos):
                try:
                    d = msg.decode(data, decode_choices=False)
                except Exception:
                    continue
                seen.append(d[sig.name])
                if pred(d[sig.name]):
                    v = d[sig.name]
                    choice = sig.choices.get(int(v)) if sig.choices else None
                    return Sample(t, v, None if choice is None else str(choice), d)
            return None

        r = self._until(find, time.time() + timeout_s)
        if r is None:
            last = seen[-1] if seen else None
            want = "a non-zero value" if value is None else f"value {value!r}"
            raise WaitForError(f"{signal}: no frame with {want} within {timeout_s} s "
                               f"({len(seen)} frames of {msg.name} read, last value {last!r})"
                               + ("" if self.alive() else "; the rig is not running"))
        return r

    # --- the recording ---------------------------------------------------------------
    def summary(self) -> dict:
        """The run's summary.json (written when the run ends: read it after the `with`)."""
        return json.loads(self._file("summary.json").read_text())

    def trace(self) -> dict[str, list[float]]:
        """trace.csv as columns (`trace["t_s"]`, `trace["total_power_kw"]`, ...)."""
        with open(self._file("trace.csv"), newline="") as f:
            rows = csv.reader(f)
            names = next(rows)
            cols: list[list[float]] = [[] for _ in names]
            for row in rows:
                for c, x in zip(cols, row):
                    c.append(float(x) if x else float("nan"))
        return dict(zip(names, cols))

    def can_log(self) -> list[can.Message]:
        """Every frame of can.log (candump -l), read with python-can's LogReader."""
        return list(can.LogReader(str(self._file("can.log"))))

    def _file(self, name: str) -> pathlib.Path:
        path = self.run_dir / name
        if not path.exists():
            raise FileNotFoundError(f"{path}: not written (yet): aea run writes it when the run ends")
        return path


def _predicate(spec: str, sig, value) -> Callable[[float], bool]:
    if value is None:
        return lambda v: v != 0
    if callable(value):
        return value
    if isinstance(value, str):
        by_name = {str(n): int(v) for v, n in (sig.choices or {}).items()}
        if value not in by_name:
            raise contract.ContractError(f"aea.dbc: {spec} has no value {value!r}"
                                         + (f"; expected one of: {', '.join(by_name)}" if by_name else
                                            " (it has no value table: give a number)"))
        want = by_name[value]
        return lambda v: int(v) == want
    half = abs(sig.scale) / 2
    return lambda v: abs(v - value) <= half
