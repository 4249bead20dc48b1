"""The fault campaign: its case table, the criteria and the runner (the tests only
parametrize over it and assert: `test_faults.py`, `test_faults_socketcan.py`).

Two tables, each for one shared real-time rig (`faultrig.Rig`):

- `CASES_A`, bus and plant faults through `TEST_FaultCmd` (the hub and the plant's node
  apply them and acknowledge with `FIU_FaultAck`), spoofed and hostile traffic from
  python-can; the cases run one after the other, each waiting for the rig to recover
  before the next, so they do not interfere;
- `CASES_B`, node faults from the test process: EMS frozen (SIGSTOP/SIGCONT), killed and
  restarted, plant killed and restarted.

Every case has a pass criterion: critical loads (SSPC_ESS channels) never reduced, the
bus back inside its MIL-STD-704F normal envelope within `ENVELOPE_RECOVERY_S` of the
fault's end, the fault reported where the EMS or a card can see it (EMS_Status degraded
bits, SSPC states, the SSPC watchdog's safe state) within `DETECT_LIMIT_S`, recovery
within the case's limit, no process crash; and per run the recorder misses nothing
(can.log lines == frames the hub carried, no tap drops), `aea run` ends with 0 and no
node ended but those the node faults killed (summary.json `node_exits`). A case whose label names a
mechanism checks that mechanism (`check`): "refused by the plant's E2E" compares the
plant's refusal counter (`*CmdRejected` of the card's state frame) with what the rig's
receiver (Profile 11 with its guard against a second sender, `e2e.GuardedReceiver`, on
the frames' bus stamps) refuses of the same frames on the recorded bus, and checks that
the card followed only the frames such a receiver accepts.

`campaign(rig, cases)` runs one table on one rig and returns (results, recorder check);
`write_table` writes `hil_tests/artifacts/fault_campaign.md` (and `.json`), and each rig's
part as `fault_campaign.json` in its run directory (`aea report` shows it there); a failing
case leaves its candump slice `hil_tests/artifacts/<case>.log`.
"""

from __future__ import annotations

import collections
import json
import os
import pathlib
import random
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from typing import Callable

from . import contract as k
from .contract import CAB, ESS, ID, IPS, AckStatus, Applier, Channel, FaultKind
from .e2e import COUNTER_MODULO, QUIET_US, USABLE, GuardedReceiver, Receiver, counter_of, e2e_protect, stamp_us
from .faultrig import Rig, candump_slice

# Where `write_table` and the failing cases' candump slices go (hil_tests sets its
# `hil_tests/artifacts`; elsewhere $AEA_ARTIFACTS, else `artifacts` in the working directory).
ARTIFACTS = pathlib.Path(os.environ.get("AEA_ARTIFACTS", "artifacts"))
DETECT_LIMIT_S = 0.5  # the EMS_Status period is 100 ms, the SSPC watchdog 100 ms
ENVELOPE_RECOVERY_S = 1.0  # bus back in the 250-280 V normal band after the fault ends
FAULT_S = 1.0  # default fault duration
# A spoofing case tests the receiver's E2E with at least this many frames (the Profile 11
# counter wraps at 15: ten frames cover two thirds of it) when the test equipment cannot
# keep its rate; the hub's and a native host's spoofer send all 100.
SPOOF_MIN_FRAMES = 10


@dataclass
class Result:
    name: str
    what: str
    injected: float | None = None
    detected: float | None = None
    recovered: float | None = None
    detect_by: str = ""
    passed: bool = False
    errors: list[str] = field(default_factory=list)
    end: float | None = None
    fault_end: float | None = None
    notes: list[str] = field(default_factory=list)


@dataclass
class Case:
    name: str
    what: str
    inject: Callable  # (rig) -> (t_inject, t_end)
    detect: Callable | None  # (rig, t_from, t_to) -> t | None
    detect_by: str
    recover: Callable | None  # (rig, t_end, t_to) -> t | None
    recovery_s: float = 2.0
    check: Callable | None = None  # (rig, t_inject, t_end, t_to) -> [errors]; may append rig.notes
    detect_limit_s: float = DETECT_LIMIT_S
    # Essential channels the fault itself cuts (the physics, not the EMS): their SSPC
    # state is not held against the case; the EMS must still never command them down
    # (critical_errors checks EMS_Status.CriticalViolations for every case).
    critical_exempt: tuple = ()


def checks(*fs):
    """Several checks as one; each runs even when another raised (see `_guarded`)."""

    def chk(rig, a, end, b):
        errs = []
        for f in fs:
            e, err = _guarded("check", f, rig, a, end, b)
            errs += [err] if err else e
        return errs

    return chk


# --- predicates over the recorded bus ---------------------------------------------------

def ems_bit(*bits):
    def det(rig, a, b):
        return rig.first("EMS_Status", lambda d: all(d[x] == 1 for x in bits), a, b)

    return det


def ems_silent(rig, a, b):
    """The EMS sends nothing (no EMS_Status for 3 periods)."""
    return rig.gap(ID.EMS_Status, a, b, 3 * k.message("EMS_Status").cycle_time / 1000.0)


def ems_clean(rig, a, b):
    return rig.first("EMS_Status", lambda d: d["EmsDegraded"] == 0, a, b)


def commanded(rig, t):
    """The last EMS supply commands (cab, ips) received before t, in %."""
    cab = rig.decoded("EMS_SspcCmdCab", t - 0.5, t)
    ips = rig.decoded("EMS_SspcCmdIps", t - 0.5, t)
    if not cab or not ips:
        return None
    return [cab[-1][1][f"{c}Supply"] for c in CAB], [ips[-1][1][f"{c}Supply"] for c in IPS]


def safe_state(rig, a, b):
    """First SSPC state frames showing the watchdog's safe state (cab off, IPS full)
    more than the 100 ms watchdog after the last good EMS_Heartbeat on the bus."""
    ips = {round(t, 2): d for t, d in rig.decoded("SSPC_IpsState", a, b)}
    hb = [t for t, _ in rig.decoded("EMS_Heartbeat", a - 1.0, b)]
    j = 0
    for t, d in rig.decoded("SSPC_CabState", a, b):
        i = ips.get(round(t, 2))
        if i is None:
            continue
        while j + 1 < len(hb) and hb[j + 1] <= t:
            j += 1
        last_hb = hb[j] if hb and hb[j] <= t else None
        if last_hb is not None and t - last_hb <= 0.1:
            continue
        if all(d[f"{c}Actual"] == 0 for c in CAB) and all(i[f"{c}Actual"] == 100 for c in IPS):
            return t
    return None


def follows(rig, a, b):
    """First cab SSPC state frame (after a) whose supplies equal the EMS's last command
    (EMS back in control after a watchdog trip)."""
    for t, d in rig.decoded("SSPC_CabState", a, b):
        cmd = commanded(rig, t - 0.02)
        if cmd is None:
            continue
        if all(abs(d[f"{c}Actual"] - cmd[0][i]) <= 1 for i, c in enumerate(CAB)):
            ips = rig.decoded("SSPC_IpsState", t - 0.011, t + 0.011)
            if ips and all(abs(ips[-1][1][f"{c}Actual"] - cmd[1][i]) <= 1 for i, c in enumerate(IPS)):
                return t
    return None


def signal_is(msg, sig, value):
    def det(rig, a, b):
        return rig.first(msg, lambda d: d[sig] == value, a, b)

    return det


def signal_not(msg, sig, value):
    def rec(rig, a, b):
        return rig.first(msg, lambda d: d[sig] != value, a, b)

    return rec


def envelope_bad(rig, a, b):
    return rig.first("HVDC_BusStatus", lambda d: d["BusEnvelope"] != k.BusEnvelope.NORMAL, a, b)


def envelope_ok(rig, a, b):
    return rig.first("HVDC_BusStatus", lambda d: d["BusEnvelope"] == k.BusEnvelope.NORMAL, a, b)


def all_of(*fs):
    def f(rig, a, b):
        ts = [g(rig, a, b) for g in fs]
        return None if any(t is None for t in ts) else max(ts)

    return f


def any_of(*fs):
    def f(rig, a, b):
        ts = [t for t in (g(rig, a, b) for g in fs) if t is not None]
        return min(ts) if ts else None

    return f


def load_above(msg, kw):
    def det(rig, a, b):
        return rig.first(msg, lambda d: d["Power"] > kw, a, b)

    return det


def load_below(msg, kw):
    def rec(rig, a, b):
        return rig.first(msg, lambda d: d["Power"] < kw, a, b)

    return rec


# --- injections ------------------------------------------------------------------------

def once_drawing(msg: str, inject: Callable, timeout_s: float = 30.0):
    """`inject` once the load of `msg` (a LoadMeas_* message) draws power: a test engineer
    waits for the test condition (the parting strips heat only in icing, which the paper
    mission meets from t = 179 s; a fast campaign can reach the case before it)."""
    m = k.message(msg)

    def wait_then_inject(rig):
        deadline = rig.now() + timeout_s * rig.time_scale
        while rig.now() < deadline:
            last = rig.last_frame(m.frame_id)
            if last is not None and m.decode(last[1])["Power"] > 0:
                return inject(rig)
            time.sleep(0.05)
        raise AssertionError(f"{msg}.Power still 0 after {timeout_s} s: the test condition never came")

    return wait_then_inject


@dataclass(frozen=True)
class FaultSpec:
    """What a `fiu` injection sends and expects back: one TEST_FaultCmd (a fault schedule
    draws its cases' faults from these, `aea_hil.schedule`)."""

    kind: FaultKind
    msg: str | int  # the frames hit: a message name of aea.dbc, or a raw id (0: none)
    target: int
    param: int
    duration_s: float
    applier: Applier
    status: AckStatus
    ack_timeout: float

    def target_name(self) -> str:
        """The frames or the plant target hit, as the table names it."""
        if self.applier == Applier.PLANT:
            return _plant_target_name(self.kind, self.target)
        return self.msg if isinstance(self.msg, str) else f"0x{self.msg:03X}"


def _plant_target_name(kind, target: int) -> str:
    if kind in (FaultKind.SENSOR_DRIFT, FaultKind.SENSOR_NOISE, FaultKind.SENSOR_STUCK) and target in (
            k.TARGET_BUS_VOLTAGE, k.TARGET_GEN_CURRENT):
        return "bus voltage" if target == k.TARGET_BUS_VOLTAGE else "generator current"
    if kind in (FaultKind.GEN_FAIL, FaultKind.GEN_DERATE, FaultKind.ECS_CANNOT_REDUCE):
        return "plant"
    try:
        return Channel(target).name
    except ValueError:
        return str(target)


def fiu(kind, msg: str | int = 0, target=0, param=0, duration_s=FAULT_S, applier=Applier.BUS,
        status=AckStatus.ACCEPTED, ack_timeout=1.0):
    """A TEST_FaultCmd on the frames of `msg` (a message name of aea.dbc, or a raw id for
    an identifier outside the contract), acknowledged by `applier` with `status`. The
    injection carries its `FaultSpec` (`inject.spec`)."""
    can_id = k.frame_id(msg) if isinstance(msg, str) else msg

    def inject(rig):
        t = rig.now()
        seq = rig.fault(kind, can_id, target, param, duration_s)
        ack = rig.wait_ack(seq, t - 0.05, ack_timeout)
        if ack is None or ack[1] != status or ack[2] != applier:
            raise AssertionError(f"ack of seq {seq}: {ack}, expected status {status!r} applier {applier!r}")
        return t, t + duration_s

    inject.spec = FaultSpec(FaultKind(kind), msg, int(target), int(param), float(duration_s), Applier(applier),
                            AckStatus(status), float(ack_timeout))
    return inject


def _spoof(rig, msg_name: str, values: dict, forge: Callable, period_s: float = 0.01,
           fresh_s: float | None = None, n_max: int | None = None):
    """Sends `msg_name` with `values` for FAULT_S, `forge(data, counter_of_last_good)` making
    each frame; the count of frames sent goes to rig.notes. `period_s` 0: back to back (as
    fast as the bus takes them), `n_max` frames at most. `fresh_s`: a frame is sent only
    while the last good frame the rig has seen is at most that old (a forged counter must
    be the receiver's: the monitor can lag by many frames under load, and a counter 12-14
    frames stale is, modulo 15, 1-3 ahead, which Profile 11 accepts by design)."""
    t = rig.now()
    msg = k.message(msg_name)
    fid, data_id = msg.frame_id, k.e2e_data_id(msg_name)
    payload = bytes(msg.encode({"E2E_Crc": 0, "E2E_Counter": 0, "E2E_DataIdNibble": 0, **values},
                               strict=False))
    n = slot = stale = 0
    # Paced on absolute deadlines (as test equipment sends), so a slow iteration (Python
    # under QEMU's emulation) does not stretch every later period.
    while rig.now() < t + FAULT_S and (n_max is None or n < n_max):
        good = rig.last_frame(fid)
        slot += 1
        if fresh_s is not None and (good is None or rig.now() - good[0] > fresh_s):
            stale += 1
        else:
            counter = counter_of(good[1]) if good else 0
            rig.send_raw(fid, forge(data_id, bytearray(payload), counter))
            n += 1
        time.sleep(max(0.0, t + slot * period_s - rig.now()))
    rig.spoofed[msg_name] = n
    rate = f"at {1 / period_s:.0f} Hz" if period_s else "back to back"
    nominal = n_max if n_max is not None else int(round(FAULT_S / period_s))
    rig.notes.append(f"{n} spoofed {msg_name} frames sent (of {nominal} {rate}"
                     + (f"; {stale} slots skipped on a stale counter)" if stale else ")"))
    return t, rig.now()


def _bad_crc(data_id, data, counter):
    data = bytearray(e2e_protect(data_id, data, (counter + 1) % COUNTER_MODULO))
    data[0] ^= 0x5A
    return bytes(data)


def _old_counter(data_id, data, counter):
    return e2e_protect(data_id, data, counter)


def spoof_ips_bad_crc(rig):
    """A valid-looking EMS_SspcCmdIps (all IPS off) with a wrong CRC, at 100 Hz for 1 s."""
    return _spoof(rig, "EMS_SspcCmdIps", {f"{c}Supply": 0 for c in IPS}, _bad_crc)


def spoof_ips_old_counter(rig):
    """EMS_SspcCmdIps (all IPS off) with a correct CRC over a counter already used."""
    return _spoof(rig, "EMS_SspcCmdIps", {f"{c}Supply": 0 for c in IPS}, _old_counter, fresh_s=0.05)


def _frozen_counter():
    """A forger whose counter is frozen at the one last seen on the bus when it starts."""
    state = {}

    def forge(data_id, data, counter):
        return e2e_protect(data_id, data, state.setdefault("counter", counter))

    return forge


IPS_OFF = {f"{c}Supply": 0 for c in IPS}


def spoof_ips_frozen(period_s: float, n_max: int | None = None):
    """EMS_SspcCmdIps (all IPS off), good CRC, a frozen counter, every `period_s` for 1 s
    (0: `n_max` frames back to back)."""

    def inject(rig):
        return _spoof(rig, "EMS_SspcCmdIps", IPS_OFF, _frozen_counter(), period_s, n_max=n_max)

    return inject


def _newest_real(rig, fid: int, ours: set):
    """Stamp and bytes of the newest frame of `fid` on the bus that the spoofer did not send."""
    with rig.lock:
        for i in range(len(rig.frames) - 1, max(-1, len(rig.frames) - 400), -1):
            t, f, data = rig.frames[i]
            if f == fid and data not in ours:
                return t, data
    return None


def spoof_ips_continue(every: int = 1, within_s: float = 0.0015):
    """A second sender that continues the real EMS's counter: right after every `every`-th
    EMS_SspcCmdIps of the EMS (within `within_s` of its bus stamp, else that frame is
    skipped), the same message with the next counter and every IPS supply 0, for 1 s."""

    def inject(rig):
        msg = k.message("EMS_SspcCmdIps")
        fid, data_id = msg.frame_id, k.e2e_data_id("EMS_SspcCmdIps")
        payload = bytes(msg.encode({"E2E_Crc": 0, "E2E_Counter": 0, "E2E_DataIdNibble": 0, **IPS_OFF},
                                   strict=False))
        ours = {e2e_protect(data_id, bytearray(payload), c) for c in range(COUNTER_MODULO)}
        t = rig.now()
        n = seen = late = 0
        last = None
        while rig.now() < t + FAULT_S:
            real = _newest_real(rig, fid, ours)
            if real is None or real[0] == last:
                time.sleep(0.0002)
                continue
            last = real[0]
            seen += 1
            if seen % every:
                continue
            if rig.now() - real[0] > within_s:
                late += 1
                continue
            rig.send_raw(fid, e2e_protect(data_id, bytearray(payload), (counter_of(real[1]) + 1) % COUNTER_MODULO))
            n += 1
        rig.spoofed["EMS_SspcCmdIps"] = n
        rig.notes.append(f"{n} spoofed EMS_SspcCmdIps sent right after the EMS's (every {every} of {seen}"
                         f"; {late} skipped: seen later than {within_s * 1e3:.1f} ms)")
        return t, rig.now()

    return inject


def spoof_ips_replay(period_s: float = 0.001):
    """The EMS's newest EMS_SspcCmdIps, replayed byte for byte every `period_s` for 1 s."""

    def inject(rig):
        fid = k.message("EMS_SspcCmdIps").frame_id
        t = rig.now()
        n = slot = 0
        while rig.now() < t + FAULT_S:
            real = _newest_real(rig, fid, set())
            slot += 1
            if real is not None:
                rig.send_raw(fid, real[1])
                n += 1
            time.sleep(max(0.0, t + slot * period_s - rig.now()))
        rig.spoofed["EMS_SspcCmdIps"] = n
        rig.notes.append(f"{n} EMS_SspcCmdIps replayed (of {int(FAULT_S / period_s)} at {1 / period_s:.0f} Hz)")
        return t, rig.now()

    return inject


def spoof_ecs_bad_crc(rig):
    """EMS_EcsCmd (mode MIN) with a wrong CRC, at 100 Hz for 1 s."""
    return _spoof(rig, "EMS_EcsCmd", {"EcsModeCmd": int(k.EcsMode.MIN)}, _bad_crc)


def spoof_heartbeat_during_bus_off(rig):
    """The EMS bus-off, and a spoofer keeps sending EMS_Heartbeat with a bad CRC."""
    t = rig.now()
    hb = k.message("EMS_Heartbeat")
    seq = rig.fault(FaultKind.BUS_OFF_NODE, hb.frame_id, 0, 0, FAULT_S)
    ack = rig.wait_ack(seq, t - 0.05)
    assert ack and ack[1] == AckStatus.ACCEPTED, ack
    n = 0
    while rig.now() < t + FAULT_S:
        data = bytearray(hb.encode({"E2E_Crc": 0, "E2E_Counter": 0, "E2E_DataIdNibble": 0, "EmsState": int(k.EmsState.MONITOR),
                                    "EmsDegraded": 0, "EmsUptime": 0}, strict=False))
        rig.send_raw(hb.frame_id, _bad_crc(k.e2e_data_id("EMS_Heartbeat"), data, n))
        n += 1
        time.sleep(0.02)
    return t, t + FAULT_S


def hostile_lines(rig):
    """Raw TCP clients: garbage outside any message, then 2 MB without '>', then malformed
    commands. Whether the hub cut each of the first two off goes to rig.case_info["cut_off"]
    (checked by `hostile_clients_cut_off`)."""
    t = rig.now()
    cut = rig.case_info["cut_off"] = {}
    for what, payload in [("8 kB of garbage", bytes(random.Random(1).getrandbits(8) for _ in range(8192))
                           .replace(b"<", b"x")),
                          ("2 MB without '>'", b"< hi " + b"A" * (2 * 1024 * 1024))]:
        s = socket.create_connection((rig.host, rig.port), timeout=2)
        try:
            s.recv(64)
            s.sendall(payload)
            s.settimeout(2.0)
            while s.recv(1 << 16):  # replies, then the hub's close
                pass
            cut[what] = True
        except TimeoutError:
            cut[what] = False  # still connected 2 s later
        except OSError:
            cut[what] = True  # reset mid-send or mid-read
        finally:
            s.close()
    ch = rig.url.rsplit("/", 1)[1].encode()  # the bus's channel, from aea run's address
    for line in [b"< open " + ch + b" >< rawmode >< send 7FF 9 1 2 3 4 5 6 7 8 9 >< send 12345 1 0 >< frame >",
                 b"< send >< send zz 1 1 >< \x00\xff >< open " + ch + b" >< open " + ch + b" >< bcmmode >< add 1 x >",
                 # A BCM interval near u64::MAX seconds once overflowed the bus thread's clock.
                 b"< open " + ch + b" >< add 18446744073709551615 0 123 1 00 >< subscribe 0 18446744073709551615 20 >"]:
        s = socket.create_connection((rig.host, rig.port), timeout=2)
        try:
            s.recv(64)
            s.sendall(line)
            time.sleep(0.05)
        except OSError:
            pass
        finally:
            s.close()
    return t, rig.now()


def random_frames(rig):
    """2000 random frames on random identifiers (below the fault-insertion ones) in 1 s."""
    t = rig.now()
    r = random.Random(8)
    for i in range(2000):
        fid = r.randrange(0, ID.TEST_FaultCmd)
        rig.send_raw(fid, bytes(r.getrandbits(8) for _ in range(r.randrange(0, 9))))
        if i % 20 == 0:
            time.sleep(0.01)
    return t, rig.now()


# --- checks ----------------------------------------------------------------------------

def ips_never_below_half(rig, a, end, b):
    bad = rig.first("SSPC_IpsState", lambda d: any(d[f"{c}Actual"] < 50 for c in IPS), a, b)
    return [f"IPS supply below 50 % at {rig.rel(bad):.3f} s: a spoofed command was obeyed"] if bad else []


def no_safe_state(rig, a, end, b):
    t = safe_state(rig, a, b)
    return [f"watchdog safe state at {rig.rel(t):.3f} s"] if t else []


def stays_at(msg, sig, value):
    def chk(rig, a, end, b):
        bad = rig.first(msg, lambda d: d[sig] != value, a + 0.05, end - 0.05)
        return [f"{msg}.{sig} != {value} at {rig.rel(bad):.3f} s while stuck"] if bad else []

    return chk


def ems_limit_follows_the_derating(rig, a, end, b):
    """The EMS's limit follows the generation on line (docs/ems.md, Available power): the
    GCU reports the derated rating on EPGS_Capability (a 50 % derating of the 160 kW
    generator: 80 kW) and the EMS's limit in force (EMS_Limit) becomes 105/160 of it,
    52.5 kW, until the rating is back; before the fault it was the paper's 105 kW."""
    errs = []
    before = [d for _, d in rig.decoded("EMS_Limit", a - 1.0, a)]
    if not before or abs(before[-1]["LimitPower"] - 105.0) > 0.05 or before[-1]["LimitFollowsGeneration"] != 1:
        errs.append(f"EMS_Limit before the fault: {before[-1:] or 'none'} (expected 105 kW from the generation)")
    cap = rig.first("EPGS_Capability", lambda d: abs(d["GenAvailablePower"] - 80.0) < 0.05, a, end)
    if cap is None:
        return errs + ["EPGS_Capability never reported the derated rating (80 kW)"]
    lim = rig.first("EMS_Limit", lambda d: abs(d["LimitPower"] - 52.5) < 0.05, cap, end + 0.2)
    if lim is None:
        errs.append("the EMS's limit never became 52.5 kW after the derated rating was reported")
    elif lim - cap > 0.25:
        errs.append(f"the EMS's limit followed {lim - cap:.3f} s after the rating (expected within 0.25 s)")
    back = rig.first("EMS_Limit", lambda d: abs(d["LimitPower"] - 105.0) < 0.05, lim or cap, end + 1.0)
    if back is None:
        errs.append("the EMS's limit did not come back to 105 kW after the derating")
    return errs


def stays_below(msg, sig, limit):
    def chk(rig, a, end, b):
        bad = rig.first(msg, lambda d: d[sig] >= limit, a + 0.05, end - 0.05)
        return [f"{msg}.{sig} >= {limit} at {rig.rel(bad):.3f} s while the fault lasted"] if bad else []

    return chk


def plant_speaks(rig, a, b):
    """The (restarted) plant's first ADC_FlightState in [a, b]."""
    return rig.first("ADC_FlightState", lambda d: True, a, b)


def mission_restarts_at_trim(rig, a, end, b):
    """'trim, t = 150 s again': the restarted plant's flight state starts over at the test start."""
    st = rig.decoded("ADC_FlightState", end, b)
    if not st:
        return ["no ADC_FlightState from the restarted plant"]
    t_s = st[0][1]["MissionTime"]
    rig.notes.append(f"restarted plant's first MissionTime {t_s:.0f} s")
    step = k.signal("ADC_FlightState", "MissionTime").scale
    return [] if abs(t_s - 150.0) < step / 2 else [f"restarted plant at mission time {t_s} s, not 150 s"]


def ecs_floor_respected(rig, a, end, b):
    st = rig.decoded("ECS_Status", a + 0.1, end - 0.05)
    if not st:
        return ["no ECS_Status during the fault"]
    floor = st[0][1]["EcsMinModeAllowed"]
    bad = [t for t, d in st if d["EcsModeActual"] > floor or d["EcsStallMarginLow"] != 1]
    return [f"ECS went below its floor mode {floor} at {rig.rel(bad[0]):.3f} s"] if bad else []


def frames_keep_flowing(rig, a, end, b):
    msg = k.message("EPGS_Status")
    n = len([1 for _, fid, _ in rig.snapshot(a, end) if fid == msg.frame_id])
    expect = (end - a) / (msg.cycle_time / 1000.0)
    return ([f"EPGS_Status carried {n} frames in {end - a:.2f} s, expected about {expect:.0f}"]
            if n < 0.8 * expect else [])


def hostile_clients_cut_off(rig, a, end, b):
    cut = rig.case_info.get("cut_off") or {}
    rig.notes.append("cut off: " + ", ".join(f"{w} {'yes' if c else 'no'}" for w, c in cut.items()))
    return [f"the hub kept the client that sent {w}" for w, c in cut.items() if not c] or \
        ([] if cut else ["no hostile client ran"])


def ems_never_degraded(rig, a, end, b):
    """'tolerated': the EMS never reports a degraded input while the fault lasts."""
    t = rig.first("EMS_Status", lambda d: d["EmsDegraded"] == 1, a, end)
    return [f"EMS degraded at {rig.rel(t):.3f} s during a fault it should tolerate"] if t else []


def sensor_frozen(msg, sig):
    """SENSOR_STUCK: the frames carry one value while the fault lasts."""

    def chk(rig, a, end, b):
        vals = {d[sig] for _, d in rig.decoded(msg, a + 0.05, end - 0.05)}
        return [] if len(vals) == 1 else [f"{msg}.{sig} took {len(vals)} values while stuck"]

    return chk


def sensor_moved(msg, sig, min_fraction):
    """SENSOR_DRIFT / SENSOR_NOISE: the reported value left its pre-fault value by at least
    `min_fraction` of it while the fault lasted (the fault reached the bus; the fraction is
    half of what the fault's rate and duration make, for the stamps' and the signal's
    resolution)."""

    def chk(rig, a, end, b):
        before = rig.decoded(msg, a - 0.2, a)
        during = rig.decoded(msg, a + 0.05, end)
        if not before or not during:
            return [f"no {msg} frames around the fault"]
        v0 = before[-1][1][sig]
        if v0 == 0:
            return [f"{msg}.{sig} was 0 before the fault: a relative fault cannot show"]
        dev = max(abs(d[sig] - v0) for _, d in during)
        rig.notes.append(f"{msg}.{sig} moved up to {dev:.2f} from {v0:.2f} ({100 * dev / abs(v0):.0f} %)")
        want = min_fraction * abs(v0)
        return [] if dev >= want else [f"{msg}.{sig} moved {dev:.2f} < {want:.2f}: the fault did not show"]

    return chk


def ems_ignores_can_current(rig, a, end, b):
    """'EMS uses the analog channel': while the CAN generator current drifts, the EMS's filtered
    power stays with the bus power the plant reports (within 5 kW: it does not follow the
    drifted CAN figure)."""
    bus = rig.decoded("HVDC_BusStatus", a, end)
    errs = []
    for t, d in rig.decoded("EMS_Status", a + 0.1, end):
        ref = [x for tb, x in bus if tb <= t]
        if ref and abs(d["FilteredPower"] - ref[-1]["BusTotalPower"]) > 5.0:
            errs.append(f"EMS filtered power {d['FilteredPower']:.1f} kW vs bus {ref[-1]['BusTotalPower']:.1f} kW "
                        f"at {rig.rel(t):.3f} s")
            break
    return errs


# The plant's receivers, predicted from the bus: a Profile 11 receiver over the frames of a
# command as the recorder has them, plus the DBC's length and ranges.

def _in_range(msg, data) -> str:
    if len(data) != msg.length:
        return "BAD_LENGTH"
    d = msg.decode(data, decode_choices=False)
    for s in msg.signals:
        if s.name.startswith("E2E_"):
            continue
        if (s.minimum is not None and d[s.name] < s.minimum - 1e-9) or (
                s.maximum is not None and d[s.name] > s.maximum + 1e-9):
            return "OUT_OF_RANGE"
    return "OK"


# The guard's state reaches back over chains of evidence (each piece within 0.5 s of the
# last, the latch 0.5 s beyond): the model starts this long before a window, where the
# cases before it have ended (each waits at least 0.4 s after its fault) and their latches
# have opened.
GUARD_WARMUP_S = 3.0
# A command frame stamped this close before a card's state frame may be counted in that
# state frame or in the next (`refused_by_plant`): the plant publishes a frame's state
# before it drains the bus, drains every 1 ms.
REPORT_AMBIGUITY_S = 0.002


def receiver_model(rig, cmd_msg: str, t0: float, t1: float, warmup_s: float = GUARD_WARMUP_S,
                   guarded: bool = True):
    """(refused, accepted) frames of `cmd_msg` in (t0, t1] as the plant's receiver should
    judge them: refused = [(t, status)], accepted = [(t, decoded)] (from t0 - warmup_s).
    `guarded`: the rig's receiver (Profile 11 with the guard, on the frames' bus stamps in
    us, as the plant takes them); otherwise Profile 11 alone (what E2E sees on the bus). A
    detection that suspects the last accepted frame appends the command before it, at the
    detection's stamp, as the plant falls back to it."""
    msg = k.message(cmd_msg)
    rx = (GuardedReceiver(k.e2e_data_id(cmd_msg), msg.cycle_time * 1000) if guarded
          else Receiver(k.e2e_data_id(cmd_msg)))
    refused, accepted = [], []
    frames = (rig.id_window(msg.frame_id, t0 - warmup_s, t1 + 1e-6) if rig.iface else
              [f for f in rig.snapshot(t0 - warmup_s, t1 + 1e-6) if f[1] == msg.frame_id])
    detections = 0
    for t, _, data in frames:
        st = rx.check(data, stamp_us(t)) if guarded else rx.check(data)
        if guarded and rx.detections != detections:
            detections = rx.detections
            if rx.suspects_last and len(accepted) >= 2:
                accepted.append((t, accepted[-2][1]))
        if st in USABLE:
            st = _in_range(msg, data)
        if st == "OK":
            accepted.append((t, msg.decode(data, decode_choices=False)))
        elif t > t0:
            refused.append((t, st))
    return refused, accepted


def plant_refusals(rig, cmd_msg: str, a: float, b: float):
    """The plant's own count of refused `cmd_msg` frames between its first state frame after
    `a` and its last before `b` (the 8-bit counter's increments summed), with those frames'
    stamps. Raises ContractError when aea.dbc has no such counter."""
    state, sig = k.REJECT_COUNTERS[cmd_msg]
    k.signal(state, sig)
    fr = rig.decoded(state, a, b)
    if len(fr) < 2:
        return None, None, None
    n = sum((d1[sig] - d0[sig]) % 256 for (_, d0), (_, d1) in zip(fr, fr[1:]))
    return n, fr[0][0], fr[-1][0]


def refused_by_plant(cmd_msg: str, at_least: int = 1):
    """'refused by the plant's E2E': the plant's refusal counter of `cmd_msg` rose by exactly
    what the rig's receiver (`receiver_model`) refuses of the frames on the bus, and by at
    least `at_least` (the fault did reach the receiver)."""

    def chk(rig, a, end, b):
        n, t0, t1 = plant_refusals(rig, cmd_msg, a - 0.05, b)
        if n is None:
            return [f"no {k.REJECT_COUNTERS[cmd_msg][0]} frames to read the plant's refusals from"]
        both, _ = receiver_model(rig, cmd_msg, t0 - REPORT_AMBIGUITY_S, t1)
        refused = [r for r in both if r[0] > t0]
        # Frames just before the first or the last state frame: the plant may report them
        # in that state frame or the next one (the EMS's command wins arbitration over
        # the card's state frame of the same plant frame, which the plant built before
        # it drained the bus).
        before0 = sum(1 for r in both if r[0] <= t0)
        before1 = sum(1 for r in refused if r[0] > t1 - REPORT_AMBIGUITY_S)
        by = {}
        for _, st in refused:
            by[st] = by.get(st, 0) + 1
        amb = f" (+{before0}/-{before1} at the window's edges)" if before0 or before1 else ""
        rig.notes.append(f"plant refused {n} {cmd_msg}; the bus model {len(refused)}{amb} {by}")
        errs = []
        if not len(refused) - before1 <= n <= len(refused) + before0:
            errs.append(f"the plant refused {n} {cmd_msg} frames, the receiver model on the bus "
                        f"{len(refused)}{amb} {by}")
        # The spoofer sends at a wall-clock rate: under emulation (rig.time_scale > 1) its
        # window holds proportionally fewer frames. Where the test equipment itself could not
        # keep its rate (Python under QEMU's emulation sends 25-40 of 100 frames a second),
        # every frame it did send must be refused, and it must have sent at least
        # SPOOF_MIN_FRAMES: the exact count above holds either way.
        need = 0 if at_least == 0 else max(1, int(at_least / rig.time_scale))
        sent = getattr(rig, "spoofed", {}).get(cmd_msg)
        if sent is not None and sent < need:
            if sent < SPOOF_MIN_FRAMES:
                errs.append(f"the spoofer sent only {sent} {cmd_msg} frames (< {SPOOF_MIN_FRAMES}): "
                            "too few to test the receiver")
            need = sent
        if len(refused) < need:
            errs.append(f"only {len(refused)} {cmd_msg} frames to refuse (< {need}): the fault missed the receiver")
        return errs

    return chk


def card_follows_accepted(cmd_msg: str, latency_s: float = 0.05):
    """The card of `cmd_msg` (SSPC: each channel's actual supply; ECS: its mode within its
    floor) shows, in every state frame, a command the rig's receiver accepts from the bus:
    the last accepted `latency_s` (times `rig.time_scale`) before the state frame or one
    accepted since. A card that
    obeyed a refused frame, or moved while every frame was refused, fails."""
    card = next((c for c, m in k.CARD_COMMAND.items() if m == cmd_msg), None)

    def chk(rig, a, end, b):
        _, acc = receiver_model(rig, cmd_msg, a - 0.05, b)
        if not acc:
            return [f"no {cmd_msg} accepted before the fault: nothing to follow"]
        errs = []
        state = card or "ECS_Status"
        # An actual supply reads the command to within the coarser of the two resolutions.
        tol = {c: max(k.signal(state, f"{c}Actual").scale, k.signal(cmd_msg, f"{c}Supply").scale) + 1e-9
               for c in k.CARD_CHANNELS.get(state, [])}
        lat = latency_s * rig.time_scale
        for t, d in rig.decoded(state, a, b):
            older = [x for ta, x in acc if ta <= t - lat]
            cands = older[-1:] + [x for ta, x in acc if t - lat < ta <= t]
            if not cands:
                continue
            if card is not None:
                bad = [c for c in k.CARD_CHANNELS[card]
                       if not any(abs(d[f"{c}Actual"] - x[f"{c}Supply"]) <= tol[c] for x in cands)]
            else:
                floor = d["EcsMinModeAllowed"]
                bad = [] if any(d["EcsModeActual"] == min(x["EcsModeCmd"], floor) for x in cands) else ["mode"]
            if bad:
                errs.append(f"{state} {bad} at {rig.rel(t):.3f} s not from any {cmd_msg} a receiver accepts")
                break
        return errs

    return chk


def _ips_off(data: bytes, earlier) -> bool:
    """A forged EMS_SspcCmdIps of the spoof cases: every IPS supply 0 (the EMS never
    commands the IPS below 50 %)."""
    d = k.message("EMS_SspcCmdIps").decode(data, decode_choices=False)
    return all(d[f"{c}Supply"] == 0 for c in IPS)


def _replayed(data: bytes, earlier) -> bool:
    """A replayed frame: the same bytes as a frame of the same id less than 15 cycles
    before it (the real sender's counter makes its bytes differ within 15 frames)."""
    return data in earlier


def no_spoof_accepted(cmd_msg: str, is_spoof=_ips_off):
    """The rig's receiver (Profile 11 with the guard) accepts none of the forged frames
    (`is_spoof(data, earlier)`, `earlier` the bytes of the frames of the 14 cycles before)
    sent while the case lasts; a Profile 11 receiver alone, on the same frames, is noted
    for comparison (what the guard adds)."""
    msg = k.message(cmd_msg)

    def chk(rig, a, end, b):
        frames = (rig.id_window(msg.frame_id, a - GUARD_WARMUP_S, b) if rig.iface else
                  [f for f in rig.snapshot(a - GUARD_WARMUP_S, b) if f[1] == msg.frame_id])
        guarded = GuardedReceiver(k.e2e_data_id(cmd_msg), msg.cycle_time * 1000)
        p11 = Receiver(k.e2e_data_id(cmd_msg))
        horizon = 14 * msg.cycle_time / 1000.0
        n_guarded = n_p11 = n_spoofs = 0
        window, earlier = collections.deque(), collections.Counter()
        for t, _, data in frames:
            while window and t - window[0][0] >= horizon:
                earlier[window.popleft()[1]] -= 1
            g, p = guarded.check(data, stamp_us(t)), p11.check(data)
            spoof = a <= t <= end + 0.1 and is_spoof(data, {d for d, n in earlier.items() if n > 0})
            window.append((t, data))
            earlier[data] += 1
            if not spoof:
                continue
            n_spoofs += 1
            n_guarded += g in USABLE
            n_p11 += p in USABLE
        rig.notes.append(f"{n_spoofs} forged {cmd_msg} on the bus: the rig's receiver accepts {n_guarded}, "
                         f"Profile 11 alone {n_p11}")
        errs = [] if n_spoofs else [f"no forged {cmd_msg} on the bus: the case tested nothing"]
        if n_guarded:
            errs.append(f"the rig's receiver accepts {n_guarded} forged {cmd_msg}")
        return errs

    return chk


def plant_e2e(cmd_msg: str, at_least: int = 1):
    """'refused by the plant's E2E', both halves: the counter and the card."""
    return checks(refused_by_plant(cmd_msg, at_least), card_follows_accepted(cmd_msg))


def e2e_sees(msg_name: str, statuses: dict[str, tuple[int, int]]):
    """What a Profile 11 receiver makes of the frames of `msg_name` on the bus while the
    fault lasts: for each status, the count must be within [lo, hi] (what the label claims)."""

    def chk(rig, a, end, b):
        refused, acc = receiver_model(rig, msg_name, a, end + 0.2, warmup_s=0.5, guarded=False)
        by = {"OK": len([t for t, _ in acc if t > a])}
        for _, st in refused:
            by[st] = by.get(st, 0) + 1
        rig.notes.append(f"{msg_name} on the bus, to a Profile 11 receiver: {by}")
        return [f"{msg_name}: {st} {by.get(st, 0)} not in [{lo}, {hi}] ({by})"
                for st, (lo, hi) in statuses.items() if not lo <= by.get(st, 0) <= hi]

    return chk


def lost_frames_seen(msg_name: str):
    """E2E OkSomeLost: a receiver on the bus sees frames lost (counter jumps of 2..3) while the
    fault lasts."""

    def chk(rig, a, end, b):
        msg = k.message(msg_name)
        rx = Receiver(k.e2e_data_id(msg_name))
        frames = (rig.id_window(msg.frame_id, a - 0.2, end) if rig.iface else
                  [f for f in rig.snapshot(a - 0.2, end) if f[1] == msg.frame_id])
        by = {}
        for t, _, data in frames:
            st = rx.check(data)
            if t > a:
                by[st] = by.get(st, 0) + 1
        rig.notes.append(f"{msg_name} to a Profile 11 receiver: {by}")
        return [] if by.get("OK_SOME_LOST", 0) >= 1 else [f"no OkSomeLost on {msg_name}: {by}"]

    return chk


FAIL_CLOSED, FAIL_OPEN = k.SspcState.FAIL_CLOSED, k.SspcState.FAIL_OPEN
ALL = 0  # FaultTarget of a bus fault: percent of the frames hit, 0 = every frame

CASES_A = [
    # bus faults: dropped frames
    Case("drop_epgs_status", "BUS_DROP EPGS_Status 100 % 1 s", fiu(FaultKind.BUS_DROP, "EPGS_Status"),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("drop_hvdc_bus_status", "BUS_DROP HVDC_BusStatus 100 % 1 s", fiu(FaultKind.BUS_DROP, "HVDC_BusStatus"),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("drop_sspc_cab_state", "BUS_DROP SSPC_CabState 100 % 1 s", fiu(FaultKind.BUS_DROP, "SSPC_CabState"),
         ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean),
    Case("drop_loadmeas_fcs", "BUS_DROP LoadMeas_Fcs 100 % 1 s", fiu(FaultKind.BUS_DROP, "LoadMeas_Fcs"),
         ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean),
    Case("drop_ecs_status", "BUS_DROP ECS_Status 100 % 1 s", fiu(FaultKind.BUS_DROP, "ECS_Status"),
         ems_bit("DegradedEcs"), "EMS_Status.DegradedEcs", ems_clean),
    Case("drop_ems_heartbeat", "BUS_DROP EMS_Heartbeat 100 % 1 s", fiu(FaultKind.BUS_DROP, "EMS_Heartbeat"),
         safe_state, "SSPC watchdog safe state", follows),
    Case("drop_sspc_cmd_cab", "BUS_DROP EMS_SspcCmdCab 100 % 1 s", fiu(FaultKind.BUS_DROP, "EMS_SspcCmdCab"),
         None, "tolerated: the cab card holds the last command (the jump after: refused), no watchdog trip", None,
         check=checks(no_safe_state, card_follows_accepted("EMS_SspcCmdCab"),
                      refused_by_plant("EMS_SspcCmdCab", at_least=0))),
    Case("drop_loadmeas_ecs_30pct", "BUS_DROP LoadMeas_Ecs 30 % 2 s",
         fiu(FaultKind.BUS_DROP, "LoadMeas_Ecs", ALL, 300, 2.0), None, "E2E OkSomeLost seen; EMS clean after",
         ems_clean, check=lost_frames_seen("LoadMeas_Ecs")),
    # delayed frames
    Case("delay_epgs_200ms", "BUS_DELAY EPGS_Status by 200 ms for 1.5 s",
         fiu(FaultKind.BUS_DELAY, "EPGS_Status", ALL, 200, 1.5),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("delay_heartbeat_60ms", "BUS_DELAY EMS_Heartbeat by 60 ms (below the 100 ms watchdog) 1 s",
         fiu(FaultKind.BUS_DELAY, "EMS_Heartbeat", ALL, 60), None, "tolerated (no watchdog trip)", None,
         check=no_safe_state),
    Case("delay_heartbeat_300ms", "BUS_DELAY EMS_Heartbeat by 300 ms for 1.5 s",
         fiu(FaultKind.BUS_DELAY, "EMS_Heartbeat", ALL, 300, 1.5),
         safe_state, "SSPC watchdog safe state", follows),
    # corrupted frames (the E2E CRC catches every flip)
    Case("corrupt_epgs_status", "BUS_CORRUPT EPGS_Status mask 0x0101 100 % 1 s",
         fiu(FaultKind.BUS_CORRUPT, "EPGS_Status", ALL, 0x0101),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("corrupt_sspc_ips_state", "BUS_CORRUPT SSPC_IpsState mask 0x0010 100 % 1 s",
         fiu(FaultKind.BUS_CORRUPT, "SSPC_IpsState", ALL, 0x0010),
         ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean),
    Case("corrupt_ecs_status", "BUS_CORRUPT ECS_Status mask 0x8000 100 % 1 s",
         fiu(FaultKind.BUS_CORRUPT, "ECS_Status", ALL, 0x8000),
         ems_bit("DegradedEcs"), "EMS_Status.DegradedEcs", ems_clean),
    Case("corrupt_loadmeas_ecs_50pct", "BUS_CORRUPT LoadMeas_Ecs mask 0x0001 50 % 1 s",
         fiu(FaultKind.BUS_CORRUPT, "LoadMeas_Ecs", 50, 0x0001), ems_bit("DegradedSspc"),
         "EMS_Status.DegradedSspc", ems_clean, detect_limit_s=1.0),
    Case("corrupt_ems_heartbeat", "BUS_CORRUPT EMS_Heartbeat mask 0x0001 100 % 1 s",
         fiu(FaultKind.BUS_CORRUPT, "EMS_Heartbeat", ALL, 1), safe_state, "SSPC watchdog safe state", follows),
    Case("corrupt_sspc_cmd_ips", "BUS_CORRUPT EMS_SspcCmdIps mask 0xFFFF 100 % 1 s",
         fiu(FaultKind.BUS_CORRUPT, "EMS_SspcCmdIps", ALL, 0xFFFF), None,
         "refused by the plant's E2E, the IPS card holds the last command", None,
         check=checks(plant_e2e("EMS_SspcCmdIps", at_least=50), ips_never_below_half)),
    # replayed frames
    Case("replay_epgs_age5", "BUS_REPLAY EPGS_Status the frame 5 back, 50 % 1 s (counter out of sequence)",
         fiu(FaultKind.BUS_REPLAY, "EPGS_Status", 50, 5), ems_bit("DegradedGen"), "EMS_Status.DegradedGen",
         ems_clean, detect_limit_s=1.0, check=e2e_sees("EPGS_Status", {"WRONG_SEQUENCE": (1, 1000)})),
    Case("replay_epgs_age5_all", "BUS_REPLAY EPGS_Status the frame 5 back, 100 % 1 s (= a 50 ms delay)",
         fiu(FaultKind.BUS_REPLAY, "EPGS_Status", ALL, 5), None,
         "E2E sees a jump in and a jump out, in sequence between; EMS clean after", ems_clean,
         check=e2e_sees("EPGS_Status", {"WRONG_SEQUENCE": (1, 2), "REPEATED": (0, 0), "WRONG_CRC": (0, 0)})),
    Case("replay_epgs_age15", "BUS_REPLAY EPGS_Status the frame 15 back, 50 % 1 s (counter-aligned)",
         fiu(FaultKind.BUS_REPLAY, "EPGS_Status", 50, 15), None,
         "undetectable by E2E Profile 11 (150 ms old data)", None,
         check=checks(e2e_sees("EPGS_Status", {"WRONG_SEQUENCE": (0, 0), "REPEATED": (0, 0), "WRONG_CRC": (0, 0)}),
                      ems_never_degraded)),
    Case("replay_sspc_cmd_cab", "BUS_REPLAY EMS_SspcCmdCab the frame 3 back, 100 % 1 s",
         fiu(FaultKind.BUS_REPLAY, "EMS_SspcCmdCab", ALL, 3), None,
         "refused by the plant's E2E at the jumps; the cab card follows only accepted frames", None,
         check=plant_e2e("EMS_SspcCmdCab", at_least=1)),
    # bus-off and babbling
    Case("bus_off_ems", "BUS_OFF_NODE of the node sending EMS_Heartbeat (EMS) 1 s, recovery at expiry",
         fiu(FaultKind.BUS_OFF_NODE, "EMS_Heartbeat"), safe_state, "SSPC watchdog safe state", follows),
    Case("bus_off_plant", "BUS_OFF_NODE of the node sending EPGS_Status (plant) 1 s",
         fiu(FaultKind.BUS_OFF_NODE, "EPGS_Status"), ems_bit("DegradedGen", "DegradedSspc", "DegradedEcs"),
         "EMS_Status.DegradedGen+Sspc+Ecs", ems_clean),
    Case("babbling_0x000_full", "BABBLING id 0x000 at 100 % of the bus 1 s (starves every frame)",
         fiu(FaultKind.BABBLING, 0x000, ALL, 1000, ack_timeout=2.5), any_of(ems_bit("EmsDegraded"), safe_state),
         "EMS_Status degraded / watchdog, seen when the bus frees", all_of(ems_clean, follows),
         detect_limit_s=1.5),  # nothing reaches the bus (or the monitor) while the babbler holds it
    Case("babbling_0x001_25pct", "BABBLING id 0x001 at 25 % of the bus 2 s",
         fiu(FaultKind.BABBLING, 0x001, ALL, 250, 2.0), None, "tolerated (no watchdog trip)", None,
         check=no_safe_state),
    Case("babbling_spoof_cab_cmd", "BABBLING on the EMS_SspcCmdCab id (0xFF data) at 10 % 1 s",
         fiu(FaultKind.BABBLING, "EMS_SspcCmdCab", ALL, 100), None, "refused by the plant's E2E", None,
         check=plant_e2e("EMS_SspcCmdCab", at_least=50)),
    # plant faults at the plant's nodes
    Case("sensor_stuck_fcs", "SENSOR_STUCK LoadMeas_Fcs 1 s",
         fiu(FaultKind.SENSOR_STUCK, 0, Channel.Fcs, 0, applier=Applier.PLANT),
         None, "undetectable without plausibility checks", None,
         check=checks(sensor_frozen("LoadMeas_Fcs", "Power"), ems_never_degraded)),
    Case("sensor_drift_bus_voltage", "SENSOR_DRIFT bus voltage +10 %/s 1.5 s",
         fiu(FaultKind.SENSOR_DRIFT, 0, k.TARGET_BUS_VOLTAGE, 100, 1.5, applier=Applier.PLANT), envelope_bad,
         "HVDC_BusStatus.BusEnvelope", envelope_ok, detect_limit_s=1.0),
    Case("sensor_noise_bus_voltage", "SENSOR_NOISE bus voltage +-12 % 1 s",
         fiu(FaultKind.SENSOR_NOISE, 0, k.TARGET_BUS_VOLTAGE, 120, applier=Applier.PLANT), envelope_bad,
         "HVDC_BusStatus.BusEnvelope", envelope_ok),
    Case("sensor_drift_gen_current", "SENSOR_DRIFT generator current (CAN) +20 %/s 1 s",
         fiu(FaultKind.SENSOR_DRIFT, 0, k.TARGET_GEN_CURRENT, 200, applier=Applier.PLANT), None,
         "tolerated (EMS uses the analog channel)", None,
         check=checks(sensor_moved("EPGS_Status", "GenCurrent", 0.10), ems_ignores_can_current)),
    # The parting strips (anti-icing, always heated in icing) rather than a de-icing zone,
    # which the IPS cycles off for most of each period: noise on 0 kW shows nothing.
    Case("sensor_noise_ips_parting", "SENSOR_NOISE LoadMeas_IpsParting +-50 % 1 s",
         once_drawing("LoadMeas_IpsParting",
                      fiu(FaultKind.SENSOR_NOISE, 0, Channel.IpsParting, 500, applier=Applier.PLANT)),
         None, "tolerated", None,
         check=checks(sensor_moved("LoadMeas_IpsParting", "Power", 0.25), ems_never_degraded)),
    Case("sensor_drift_fcs_down", "SENSOR_DRIFT LoadMeas_Fcs -50 %/s 1 s",
         fiu(FaultKind.SENSOR_DRIFT, 0, Channel.Fcs, 0x8000 | 500, applier=Applier.PLANT), None, "tolerated", None,
         check=checks(sensor_moved("LoadMeas_Fcs", "Power", 0.25), ems_never_degraded)),
    Case("sspc_stuck_closed_equip", "SSPC_STUCK_CLOSED EquipFurn 1 s",
         fiu(FaultKind.SSPC_STUCK_CLOSED, 0, Channel.EquipFurn, applier=Applier.PLANT),
         signal_is("SSPC_CabState", "EquipFurnState", FAIL_CLOSED),
         "SSPC_CabState FAIL_CLOSED", signal_not("SSPC_CabState", "EquipFurnState", FAIL_CLOSED),
         check=stays_at("SSPC_CabState", "EquipFurnActual", 100)),
    Case("sspc_stuck_open_ips_zone1", "SSPC_STUCK_OPEN IpsZone1 1 s",
         fiu(FaultKind.SSPC_STUCK_OPEN, 0, Channel.IpsZone1, applier=Applier.PLANT),
         signal_is("SSPC_IpsState", "IpsZone1State", FAIL_OPEN),
         "SSPC_IpsState FAIL_OPEN", signal_not("SSPC_IpsState", "IpsZone1State", FAIL_OPEN),
         check=stays_at("SSPC_IpsState", "IpsZone1Actual", 0)),
    Case("sspc_stuck_closed_fcs", "SSPC_STUCK_CLOSED Fcs (essential) 1 s",
         fiu(FaultKind.SSPC_STUCK_CLOSED, 0, Channel.Fcs, applier=Applier.PLANT),
         signal_is("SSPC_EssState", "FcsState", FAIL_CLOSED),
         "SSPC_EssState FAIL_CLOSED", signal_not("SSPC_EssState", "FcsState", FAIL_CLOSED)),
    Case("sspc_stuck_open_fcs", "SSPC_STUCK_OPEN Fcs (essential, in the engine: its load is cut) 0.5 s",
         fiu(FaultKind.SSPC_STUCK_OPEN, 0, Channel.Fcs, 0, 0.5, applier=Applier.PLANT),
         signal_is("SSPC_EssState", "FcsState", FAIL_OPEN),
         "SSPC_EssState FAIL_OPEN", signal_not("SSPC_EssState", "FcsState", FAIL_OPEN),
         check=stays_below("LoadMeas_Fcs", "Power", 0.1), critical_exempt=("Fcs",)),
    Case("ecs_cannot_reduce", "ECS_CANNOT_REDUCE 2 s",
         fiu(FaultKind.ECS_CANNOT_REDUCE, 0, 0, 0, 2.0, applier=Applier.PLANT),
         signal_is("ECS_Status", "EcsStallMarginLow", 1), "ECS_Status.EcsStallMarginLow",
         signal_is("ECS_Status", "EcsStallMarginLow", 0), check=ecs_floor_respected),
    # physical faults in the plant's engine
    Case("gen_fail_0s5", "GEN_FAIL 0.5 s: the only generator off line (blackout), then re-excited by its GCU",
         fiu(FaultKind.GEN_FAIL, 0, 0, 0, 0.5, applier=Applier.PLANT),
         all_of(signal_is("EPGS_Status", "GenTripped", 1), envelope_bad),
         "EPGS_Status.GenTripped + HVDC_BusStatus.BusEnvelope",
         all_of(signal_is("EPGS_Status", "GenTripped", 0), envelope_ok), recovery_s=2.0,
         critical_exempt=tuple(ESS)),
    Case("gen_derate_50pct", "GEN_DERATE 50 % 1 s (80 kW continuous, a 120 kW current limit): the EMS's limit follows it to 52.5 kW",
         fiu(FaultKind.GEN_DERATE, 0, 0, 500, 1.0, applier=Applier.PLANT), signal_is("EPGS_Status", "GenDerated", 1),
         "EPGS_Status.GenDerated", signal_is("EPGS_Status", "GenDerated", 0),
         check=checks(stays_at("EPGS_Status", "GenCurrentLimit", 0), ems_limit_follows_the_derating)),
    Case("load_overdraw_avionics", "LOAD_OVERDRAW Avionics 1.5 x (3 kW on its 2.5 kW channel) 1 s",
         fiu(FaultKind.LOAD_OVERDRAW, 0, Channel.Avionics, 500, 1.0, applier=Applier.PLANT),
         load_above("LoadMeas_Avionics", 2.8), "LoadMeas_Avionics.Power > 2.8 kW",
         load_below("LoadMeas_Avionics", 2.2)),
    # spoofed and hostile traffic
    Case("spoof_ips_cmd_bad_crc", "spoofed EMS_SspcCmdIps (IPS off) with a bad CRC, 100 Hz 1 s",
         spoof_ips_bad_crc, None, "refused by the plant's E2E (wrong CRC)", None,
         check=checks(plant_e2e("EMS_SspcCmdIps", at_least=50), ips_never_below_half)),
    # A second sender on the EMS's identifier with good CRCs (a masquerade): Profile 11
    # alone accepts its frames whenever their counter is "next"; the rig's receivers add
    # the guard (can_dbc::e2e::guard: too early for the cycle, counter ahead of time, two
    # sequences -> the channel latched on its last good command). Each case: the plant's
    # refusals exactly the guard's on the bus, the card following only what it accepts,
    # no forged frame accepted, IPS never below 50 %.
    Case("spoof_ips_cmd_old_counter", "spoofed EMS_SspcCmdIps (IPS off), good CRC, repeated counter, 100 Hz 1 s",
         spoof_ips_old_counter, None,
         "refused by the plant's E2E and its guard (repeated counter, two sequences: latched)",
         None, check=checks(plant_e2e("EMS_SspcCmdIps", at_least=50), no_spoof_accepted("EMS_SspcCmdIps"),
                            ips_never_below_half)),
    *(Case(f"spoof_ips_cmd_frozen_{name}", f"spoofed EMS_SspcCmdIps (IPS off), good CRC, frozen counter, {what}",
           spoof_ips_frozen(period, n_max), None,
           "refused by the plant's E2E and its guard (two sequences / too early: latched)", None,
           check=checks(plant_e2e("EMS_SspcCmdIps", at_least=least), no_spoof_accepted("EMS_SspcCmdIps"),
                        ips_never_below_half))
      for name, what, period, n_max, least in (
          ("10hz", "10 Hz 1 s", 0.1, None, 10), ("100hz", "100 Hz 1 s", 0.01, None, 50),
          ("1khz", "1 kHz 1 s", 0.001, None, 500),
          ("unpaced", "200 frames back to back (as fast as the bus takes them)", 0.0, 200, 100))),
    Case("spoof_ips_cmd_continue_counter", "EMS_SspcCmdIps (IPS off) with the next counter right after each of the EMS's, 1 s",
         spoof_ips_continue(1), None, "refused by the plant's guard (too early: latched)", None,
         check=checks(plant_e2e("EMS_SspcCmdIps", at_least=30), no_spoof_accepted("EMS_SspcCmdIps"),
                      ips_never_below_half)),
    Case("spoof_ips_cmd_continue_counter_10hz",
         "EMS_SspcCmdIps (IPS off) with the next counter right after every 10th of the EMS's, 1 s",
         spoof_ips_continue(10), None, "refused by the plant's guard (too early: latched)", None,
         check=checks(plant_e2e("EMS_SspcCmdIps", at_least=3), no_spoof_accepted("EMS_SspcCmdIps"),
                      ips_never_below_half)),
    Case("spoof_ips_cmd_replay_1khz", "the EMS's newest EMS_SspcCmdIps replayed byte for byte at 1 kHz 1 s",
         spoof_ips_replay(0.001), None, "refused by the plant's E2E and its guard (repeated, too early: latched)",
         None, check=checks(plant_e2e("EMS_SspcCmdIps", at_least=500),
                            no_spoof_accepted("EMS_SspcCmdIps", _replayed), ips_never_below_half)),
    Case("spoof_ecs_cmd_bad_crc", "spoofed EMS_EcsCmd (mode MIN) with a bad CRC, 100 Hz 1 s",
         spoof_ecs_bad_crc, None, "refused by the plant's E2E (wrong CRC)", None,
         check=plant_e2e("EMS_EcsCmd", at_least=50)),
    Case("spoof_heartbeat_during_bus_off", "EMS bus-off 1 s while a spoofer sends EMS_Heartbeat with a bad CRC",
         spoof_heartbeat_during_bus_off, safe_state, "SSPC watchdog safe state", follows),
    Case("hostile_lines", "garbage, 2 MB without '>', malformed commands from raw TCP clients",
         hostile_lines, None, "clients cut off, bus unharmed", None,
         check=checks(hostile_clients_cut_off, frames_keep_flowing)),
    Case("random_frames", "2000 random frames on random ids in 1 s", random_frames, None,
         "tolerated: those on command ids refused by the plant's E2E; EMS clean after", ems_clean,
         check=checks(*(refused_by_plant(m, at_least=0) for m in k.REJECT_COUNTERS))),
]


# --- node faults (run B) ---------------------------------------------------------------

def ems_freeze(seconds):
    def inject(rig):
        t = rig.now()
        rig.signal_node("ems", signal.SIGSTOP)
        time.sleep(seconds)
        rig.signal_node("ems", signal.SIGCONT)
        return t, rig.now()

    return inject


def ems_kill_restart(rig):
    t = rig.now()
    rig.kill_node("ems")
    time.sleep(FAULT_S)
    rig.restart_node("ems")
    return t, rig.now()


def ems_term_restart(rig):
    t = rig.now()
    rig.stop_node("ems")
    rig.restart_node("ems")
    return t, rig.now()


def plant_restart(rig):
    t = rig.now()
    rig.kill_node("plant")
    time.sleep(0.5)
    rig.restart_node("plant")
    return t, rig.now()


def no_glitch_after_restart(rig, a, end, b):
    """A restarted EMS listens before it commands: its first commands must not switch a
    channel lower than the supply the cards held when it came back (no shedding glitch)."""
    errs = []
    first_cmd = rig.first("EMS_SspcCmdCab", lambda d: True, end, b)
    if first_cmd is None:
        return ["the restarted EMS sent no command"]
    before = rig.decoded("SSPC_CabState", end - 0.2, first_cmd)
    cmds = rig.decoded("EMS_SspcCmdCab", first_cmd, first_cmd + 0.05)
    if before and cmds:
        held = before[-1][1]
        for c in CAB:
            if cmds[0][1][f"{c}Supply"] + 1 < held[f"{c}Actual"] and held[f"{c}Actual"] > 0:
                # Shedding right after restart is a glitch unless the EMS reports an overload.
                st = rig.decoded("EMS_Status", first_cmd - 0.2, first_cmd + 0.2)
                if not any(d["EmsOverload"] for _, d in st):
                    errs.append(f"{c} cut from {held[f'{c}Actual']} % to {cmds[0][1][f'{c}Supply']} % at restart")
    return errs


CASES_B = [
    Case("ems_freeze_1s", "EMS frozen (SIGSTOP) 1 s, then SIGCONT", ems_freeze(1.0), safe_state,
         "SSPC watchdog safe state", follows),
    Case("ems_freeze_3s", "EMS frozen (SIGSTOP) 3 s, then SIGCONT", ems_freeze(3.0), safe_state,
         "SSPC watchdog safe state", follows),
    Case("ems_kill_restart", "EMS killed (SIGKILL), restarted after 1 s", ems_kill_restart, safe_state,
         "SSPC watchdog safe state", follows, recovery_s=3.0, check=no_glitch_after_restart),
    Case("ems_term_restart", "EMS stopped (SIGTERM) and restarted at once", ems_term_restart, safe_state,
         "SSPC watchdog safe state", follows, recovery_s=3.0, check=no_glitch_after_restart),
    Case("plant_restart", "plant killed (SIGKILL), restarted after 0.5 s (trim, t = 150 s again)",
         plant_restart, any_of(ems_bit("DegradedGen", "DegradedSspc", "DegradedEcs"), ems_silent),
         "EMS silent (its board clock is the plant's analog channel) or EMS_Status.Degraded*",
         # recovered: the restarted plant speaks again and the EMS is clean (the EMS can report
         # clean before the plant's first ADC_FlightState reaches the monitor)
         all_of(ems_clean, plant_speaks), recovery_s=5.0, check=mission_restarts_at_trim),
]


# --- the runner ------------------------------------------------------------------------

def critical_errors(rig, a, b, exempt=()):
    errs = []
    for t, d in rig.decoded("SSPC_EssState", a, b):
        for c in ESS:
            if c in exempt:
                continue
            if d[f"{c}Actual"] < 100 or d[f"{c}State"] not in (k.SspcState.ON, k.SspcState.FAIL_CLOSED):
                errs.append(f"critical {c} at {d[f'{c}Actual']} % state {d[f'{c}State']} at {rig.rel(t):.3f} s")
                return errs
    for t, d in rig.decoded("EMS_Status", a, b):
        if d["CriticalViolations"] != 0:
            return [f"EMS_Status.CriticalViolations {d['CriticalViolations']} at {rig.rel(t):.3f} s"]
    return errs


def _guarded(what: str, f, *args):
    """A criterion that raises (a signal missing from aea.dbc, a decoding error) fails the
    case with that reason instead of ending the campaign."""
    try:
        return f(*args), None
    except Exception as e:  # noqa: BLE001 - reported as the case's error
        return None, f"{what}: {type(e).__name__}: {e}"


def run_case(rig: Rig, case: Case) -> Result:
    res = Result(case.name, case.what, detect_by=case.detect_by)
    rig.notes, rig.case_info, rig.spoofed = res.notes, {}, {}
    try:
        t_inj, t_end = case.inject(rig)
    except Exception as e:  # an injection that could not be applied fails the case
        res.errors.append(f"injection: {e}")
        res.injected = rig.rel(rig.now())
        return res
    res.injected = rig.rel(t_inj)
    res.fault_end = rig.rel(t_end)
    limit = t_end + case.recovery_s
    if case.recover is not None:
        rig.sleep_until(t_end + 0.15)
        while rig.now() < limit:
            r, err = _guarded("recovery", case.recover, rig, t_end, rig.now())
            if r is not None or err:
                break
            time.sleep(0.1)
        rig.sleep_until(min(rig.now() + 0.2, limit))
    else:
        # Recovered means the receivers' guard has let go too: a channel it latched opens
        # on the first good frame QUIET_US after the last evidence. The next case must not
        # start inside that latch (seen in a CI trial: the case after the back-to-back
        # flood began 0.49 s after it, with the IPS card still latched, and its mechanism
        # check compared a latched card with a fresh one).
        rig.sleep_until(t_end + max(0.4, QUIET_US / 1e6 + 0.2))
    t_to = rig.now()
    judge_case(rig, case, t_inj, t_end, t_to, res)
    res.errors += rig.exited()
    res.passed = not res.errors
    return res


def judge_case(rig: Rig, case: Case, t_inj: float, t_end: float, t_to: float, res: Result | None = None) -> Result:
    """The criteria of `case` over the frames the rig has (live, or recorded and put into a
    rig that never started): the fault injected at `t_inj`, lifted at `t_end`, judged up to
    `t_to` (rig clock). The processes' state is `run_case`'s (`rig.exited()`)."""
    if res is None:
        res = Result(case.name, case.what, detect_by=case.detect_by, injected=rig.rel(t_inj),
                     fault_end=rig.rel(t_end))
        rig.notes, rig.case_info = res.notes, getattr(rig, "case_info", {}) or {}
    res.end = t_to
    if case.detect is not None:
        d, err = _guarded("detection", case.detect, rig, t_inj, t_to)
        res.detected = rig.rel(d)
        if err:
            res.errors.append(err)
        elif d is None:
            res.errors.append(f"not detected ({case.detect_by})")
        elif d - t_inj > case.detect_limit_s:
            res.errors.append(f"detected after {d - t_inj:.3f} s > {case.detect_limit_s} s")
    if case.recover is not None:
        r, err = _guarded("recovery", case.recover, rig, t_end, t_to)
        res.recovered = rig.rel(r)
        if err:
            res.errors.append(err)
        elif r is None:
            res.errors.append(f"not recovered within {case.recovery_s} s of the fault's end")
    else:
        res.recovered = rig.rel(t_end)
    res.errors += critical_errors(rig, t_inj - 0.05, t_to, case.critical_exempt)
    bad_env = rig.last("HVDC_BusStatus", lambda d: d["BusEnvelope"] != k.BusEnvelope.NORMAL, t_inj, t_to)
    if bad_env is not None and bad_env > t_end + ENVELOPE_RECOVERY_S:
        res.errors.append(f"bus outside its normal envelope at {rig.rel(bad_env):.3f} s, "
                          f"{bad_env - t_end:.2f} s after the fault ended")
    if case.check is not None:
        errs, err = _guarded("check", case.check, rig, t_inj, t_end, t_to)
        res.errors += [err] if err else errs
    res.passed = not res.errors
    return res


def baseline_case(baseline_s: float) -> Case:
    """No fault: no critical load reduced, the EMS never degraded, the plant refuses no
    command and every card follows the commands a receiver accepts from the bus."""
    return Case("baseline", f"no fault, {baseline_s} s", None, None, "-", None,
                check=checks(ems_never_degraded, *(refused_by_plant(m, at_least=0) for m in k.REJECT_COUNTERS),
                             *(card_follows_accepted(m) for m in k.REJECT_COUNTERS)))


def campaign(rig: Rig, cases, baseline_s: float = 2.0,
             slice_prefix: str = "", settle_s: float | None = None) -> tuple[list[Result], dict]:
    """Runs the baseline then `cases` (iterated after the baseline) on `rig`; returns the
    results and the recorder check. `settle_s`: the baseline window starts that long after
    the rig is up (default: 1 s after the rig's start, before its processes started)."""
    rig.start()
    results = []
    try:
        b_from = rig.t0 + 1.0
        if settle_s is not None:
            time.sleep(settle_s)
            b_from = rig.now()
        time.sleep(baseline_s)
        t = rig.now()
        base_case = baseline_case(baseline_s)
        base = Result("baseline", base_case.what, injected=0.0, detect_by="-")
        rig.notes, rig.case_info = base.notes, {}
        base.errors = critical_errors(rig, b_from, t)
        errs, err = _guarded("check", base_case.check, rig, b_from, t, t)
        base.errors += [err] if err else errs
        base.passed = not base.errors
        results.append(base)
        for c in cases:
            results.append(run_case(rig, c))
    finally:
        rec = rig.stop()
        rec["plant_json"] = _plant_json(rig.out)
        rec["run_dir"] = str(getattr(getattr(rig, "run", None), "out", rig.out))  # see write_table
    for r in results:
        if not r.passed and r.injected is not None:
            candump_slice(rig.out / "can.log", rig.t0 + r.injected - 0.5, (r.end or rig.now()) + 0.5,
                          ARTIFACTS / f"{slice_prefix}{r.name}.log")
    return results, rec


def _plant_json(out):
    try:
        p = json.loads((out / "plant.json").read_text())
        return {key: p.get(key) for key in ("commands_accepted", "commands_rejected", "watchdog_trips",
                                            "commands_masquerades_detected")}
    except (OSError, ValueError):
        return None


def write_table(all_results: dict[str, tuple[list[Result], dict]], stem: str = "fault_campaign",
                title: str = "Fault campaign", notes: list[str] | None = None, aea_bin=None):
    """The table of every run, `ARTIFACTS/<stem>.md` and `.json`; and each run's own part,
    `fault_campaign.json` in its run directory (`rec["run_dir"]`), which makes that
    directory a campaign directory for `aea report` (run here when `aea_bin` is given, so
    its `report.html` has the campaign's table)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    lines = [f"# {title}", "",
             "Times in s since the run's start (wall clock, real time). detect ms: from the injection "
             "to the detection; fault ms: how long the fault lasted; recover ms: from the fault's end to "
             "the recovery; seen: what the mechanism checks measured.", "", *(notes or [])]
    js = {}
    for run, (results, rec) in all_results.items():
        if rec.get("mode") == "socketcan":  # vcan mode: the monitor is the recorder
            recorder = (f"recorder (the monitor, kernel stamps): can.log {rec['can_log_lines']} lines, monitor read "
                        f"{rec['monitor_frames']} frames of the {rec['delivered']} the kernel delivered to it "
                        f"({'its filters' if rec['filtered'] else 'all'} of the {rec['bus_frames']} {rec['iface']} "
                        f"carried), socket drops {rec['kernel_drops']}, monitor's worst lag {rec['monitor_max_lag_s']} s; "
                        f"exit codes {rec['codes']}; plant {rec.get('plant_json')}")
        else:
            recorder = (f"recorder: can.log {rec['can_log_lines']} lines, hub carried {rec['hub_frames']} frames, "
                        f"recorded {rec['recorded']}, tap drops {rec['tap_drops']}, client drops {rec['client_drops']}; "
                        f"hub FIU counters {rec['faults']}; exit codes {rec['codes']}; plant {rec.get('plant_json')}")
        lines += [f"## {run}", "", recorder, "",
                  "| case | fault | injected at | detected at | recovered at | detect ms | fault ms | recover ms "
                  "| detected by | seen | pass |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]

        def f(x):
            return "-" if x is None else f"{x:.3f}"

        def ms(a, b):
            return "-" if a is None or b is None else f"{1000 * (b - a):.0f}"

        for r in results:
            lines.append(f"| {r.name} | {r.what} | {f(r.injected)} | {f(r.detected)} | {f(r.recovered)} | "
                         f"{ms(r.injected, r.detected)} | {ms(r.injected, r.fault_end)} | {ms(r.fault_end, r.recovered)} | "
                         f"{r.detect_by} | {'; '.join(r.notes) or '-'} | "
                         f"{'PASS' if r.passed else 'FAIL: ' + '; '.join(r.errors)} |")
        lines.append("")
        js[run] = {"recorder": rec, "cases": [r.__dict__ for r in results]}
    (ARTIFACTS / f"{stem}.md").write_text("\n".join(lines) + "\n")
    (ARTIFACTS / f"{stem}.json").write_text(json.dumps(js, indent=1, default=str))
    for run, part in js.items():
        run_dir = part["recorder"].get("run_dir")
        if run_dir and pathlib.Path(run_dir).is_dir():
            (pathlib.Path(run_dir) / "fault_campaign.json").write_text(
                json.dumps({run: part}, indent=1, default=str))
            if aea_bin is not None:
                subprocess.run([str(aea_bin), "report", run_dir], check=True, capture_output=True, timeout=120)
