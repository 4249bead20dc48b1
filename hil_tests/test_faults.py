"""The fault campaign: scripted fault insertion on the running rig, in real time.

Two shared runs (hub + EMS + plant as real-time processes, `faultrig.Rig`):

- run A, bus and plant faults through `TEST_FaultCmd` (the hub and the plant's node
  apply them and acknowledge with `FIU_FaultAck`), spoofed and hostile traffic from
  python-can; the cases run one after the other, each waiting for the rig to recover
  before the next, so they do not interfere;
- run B, node faults from the test process: EMS frozen (SIGSTOP/SIGCONT), killed and
  restarted, plant killed and restarted.

Every case has a pass criterion: critical loads (SSPC_ESS channels) never reduced, the
bus back inside its MIL-STD-704F normal envelope within `ENVELOPE_RECOVERY_S` of the
fault's end, the fault reported where the EMS or a card can see it (EMS_Status degraded
bits, SSPC states, the SSPC watchdog's safe state) within `DETECT_LIMIT_S`, recovery
within the case's limit, no process crash; and per run the recorder misses nothing
(can.log lines == frames the hub carried, no tap drops). The run writes
`hil_tests/artifacts/fault_campaign.md` (and `.json`) and, for a failing case, its
candump slice `hil_tests/artifacts/<case>.log`.

Environment: `FAULT_CAMPAIGN=0` skips the campaign.
"""

from __future__ import annotations

import json
import os
import pathlib
import random
import signal
import socket
import time
from dataclasses import dataclass, field
from typing import Callable

import pytest

from faultrig import (
    ACCEPTED,
    APPLIER_BUS,
    APPLIER_PLANT,
    BABBLING,
    BUS_CORRUPT,
    BUS_DELAY,
    BUS_DROP,
    BUS_OFF_NODE,
    BUS_REPLAY,
    ECS_CANNOT_REDUCE,
    GEN_DERATE,
    GEN_FAIL,
    LOAD_OVERDRAW,
    REJECTED,
    SENSOR_DRIFT,
    SENSOR_NOISE,
    SENSOR_STUCK,
    SSPC_STUCK_CLOSED,
    SSPC_STUCK_OPEN,
    Rig,
    candump_slice,
    e2e_protect,
)

pytestmark = pytest.mark.skipif(os.environ.get("FAULT_CAMPAIGN") == "0", reason="FAULT_CAMPAIGN=0")

ARTIFACTS = pathlib.Path(__file__).resolve().parent / "artifacts"
DETECT_LIMIT_S = 0.5  # the EMS_Status period is 100 ms, the SSPC watchdog 100 ms
ENVELOPE_RECOVERY_S = 1.0  # bus back in the 250-280 V normal band after the fault ends
FAULT_S = 1.0  # default fault duration
CAB = ["EquipFurn", "IntLights", "Ife"]
IPS = ["IpsParting", "IpsZone1", "IpsZone2", "IpsZone3"]
ESS = ["Ecs", "Fcs", "Lgs", "Avionics"]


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


@dataclass
class Case:
    name: str
    what: str
    inject: Callable  # (rig) -> (t_inject, t_end)
    detect: Callable | None  # (rig, t_from, t_to) -> t | None
    detect_by: str
    recover: Callable | None  # (rig, t_end, t_to) -> t | None
    recovery_s: float = 2.0
    check: Callable | None = None  # (rig, t_inject, t_end, t_to) -> [errors]
    detect_limit_s: float = DETECT_LIMIT_S
    # Essential channels the fault itself cuts (the physics, not the EMS): their SSPC
    # state is not held against the case; the EMS must still never command them down
    # (critical_errors checks EMS_Status.CriticalViolations for every case).
    critical_exempt: tuple = ()


# --- predicates over the recorded bus ---------------------------------------------------

def ems_bit(*bits):
    def det(rig, a, b):
        return rig.first("EMS_Status", lambda d: all(d[x] == 1 for x in bits), a, b)

    return det


def ems_silent(rig, a, b):
    """The EMS sends nothing (no EMS_Status for 3 periods)."""
    return rig.gap(0x150, a, b, 0.3)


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
        if all(abs(d[f"{c}Actual"] - cmd[0][k]) <= 1 for k, c in enumerate(CAB)):
            ips = rig.decoded("SSPC_IpsState", t - 0.011, t + 0.011)
            if ips and all(abs(ips[-1][1][f"{c}Actual"] - cmd[1][k]) <= 1 for k, c in enumerate(IPS)):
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
    return rig.first("HVDC_BusStatus", lambda d: d["BusEnvelope"] != 0, a, b)


def envelope_ok(rig, a, b):
    return rig.first("HVDC_BusStatus", lambda d: d["BusEnvelope"] == 0, a, b)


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


def ack_of(status, applier):
    """Detection = the applier's ack with this status (for faults only the FIU sees)."""

    def det(rig, a, b):
        for t, st, ap in rig.acks(rig.seq, a):
            if st == status and ap == applier and t < b:
                return t
        return None

    return det


# --- injections ------------------------------------------------------------------------

def fiu(kind, can_id=0, target=0, param=0, duration_s=FAULT_S, applier=APPLIER_BUS, status=ACCEPTED,
        ack_timeout=1.0):
    def inject(rig):
        t = rig.now()
        seq = rig.fault(kind, can_id, target, param, duration_s)
        ack = rig.wait_ack(seq, t - 0.05, ack_timeout)
        if ack is None or ack[1] != status or ack[2] != applier:
            raise AssertionError(f"ack of seq {seq}: {ack}, expected status {status} applier {applier}")
        return t, t + duration_s

    return inject


def spoof_ips_bad_crc(rig):
    """A valid-looking EMS_SspcCmdIps (all IPS off) with a wrong CRC, at 100 Hz for 1 s."""
    t = rig.now()
    msg = rig.db.get_message_by_name("EMS_SspcCmdIps")
    while rig.now() < t + FAULT_S:
        good = rig.last_frame(0x011)
        counter = good[1][1] & 0x0F if good else 0
        data = bytearray(msg.encode({"E2E_Crc": 0, "E2E_Counter": 0, "E2E_DataIdNibble": 0,
                                     **{f"{c}Supply": 0 for c in IPS}}, strict=False))
        data = bytearray(e2e_protect(0xA11, data, (counter + 1) % 15))
        data[0] ^= 0x5A
        rig.send_raw(0x011, bytes(data))
        time.sleep(0.01)
    return t, rig.now()


def spoof_ips_old_counter(rig):
    """EMS_SspcCmdIps (all IPS off) with a correct CRC over a counter already used."""
    t = rig.now()
    msg = rig.db.get_message_by_name("EMS_SspcCmdIps")
    while rig.now() < t + FAULT_S:
        good = rig.last_frame(0x011)
        counter = good[1][1] & 0x0F if good else 0
        data = bytearray(msg.encode({"E2E_Crc": 0, "E2E_Counter": 0, "E2E_DataIdNibble": 0,
                                     **{f"{c}Supply": 0 for c in IPS}}, strict=False))
        rig.send_raw(0x011, e2e_protect(0xA11, data, counter))
        time.sleep(0.01)
    return t, rig.now()


def spoof_heartbeat_during_bus_off(rig):
    """The EMS bus-off, and a spoofer keeps sending EMS_Heartbeat with a bad CRC."""
    t = rig.now()
    seq = rig.fault(BUS_OFF_NODE, 0x050, 0, 0, FAULT_S)
    ack = rig.wait_ack(seq, t - 0.05)
    assert ack and ack[1] == ACCEPTED, ack
    n = 0
    while rig.now() < t + FAULT_S:
        rig.send_raw(0x050, bytes([0x00, 0xA0 | (n % 15), 1, 0, 0, 0]))
        n += 1
        time.sleep(0.02)
    return t, t + FAULT_S


def hostile_lines(rig):
    """Raw TCP clients: garbage outside any message, then 2 MB without '>'."""
    t = rig.now()
    for payload in [bytes(random.Random(1).getrandbits(8) for _ in range(8192)).replace(b"<", b"x"),
                    b"< hi " + b"A" * (2 * 1024 * 1024)]:
        s = socket.create_connection((rig.host, rig.port), timeout=2)
        try:
            s.recv(64)
            s.sendall(payload)
        except OSError:
            pass  # cut off mid-send: what we want
        finally:
            s.close()
    for line in [b"< open vcan0 >< rawmode >< send 7FF 9 1 2 3 4 5 6 7 8 9 >< send 12345 1 0 >< frame >",
                 b"< send >< send zz 1 1 >< \x00\xff >< open vcan0 >< open vcan0 >< bcmmode >< add 1 x >",
                 # A BCM interval near u64::MAX seconds once overflowed the bus thread's clock.
                 b"< open vcan0 >< add 18446744073709551615 0 123 1 00 >< subscribe 0 18446744073709551615 20 >"]:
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
    """2000 random frames on random identifiers (not the fault-insertion ones) in 1 s."""
    t = rig.now()
    r = random.Random(8)
    for i in range(2000):
        fid = r.randrange(0, 0x7D0)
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


def ecs_floor_respected(rig, a, end, b):
    st = rig.decoded("ECS_Status", a + 0.1, end - 0.05)
    if not st:
        return ["no ECS_Status during the fault"]
    floor = st[0][1]["EcsMinModeAllowed"]
    bad = [t for t, d in st if d["EcsModeActual"] > floor or d["EcsStallMarginLow"] != 1]
    return [f"ECS went below its floor mode {floor} at {rig.rel(bad[0]):.3f} s"] if bad else []


def frames_keep_flowing(rig, a, end, b):
    n = len([1 for _, fid, _ in rig.snapshot(a, end) if fid == 0x020])
    expect = (end - a) / 0.01
    return [f"EPGS_Status carried {n} frames in {end - a:.2f} s, expected about {expect:.0f}"] if n < 0.8 * expect else []


def load_above(msg, kw):
    def det(rig, a, b):
        return rig.first(msg, lambda d: d["Power"] > kw, a, b)

    return det


def load_below(msg, kw):
    def rec(rig, a, b):
        return rig.first(msg, lambda d: d["Power"] < kw, a, b)

    return rec



CASES_A = [
    # bus faults: dropped frames
    Case("drop_epgs_status", "BUS_DROP 0x020 EPGS_Status 100 % 1 s", fiu(BUS_DROP, 0x020),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("drop_hvdc_bus_status", "BUS_DROP 0x021 HVDC_BusStatus 100 % 1 s", fiu(BUS_DROP, 0x021),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("drop_sspc_cab_state", "BUS_DROP 0x030 SSPC_CabState 100 % 1 s", fiu(BUS_DROP, 0x030),
         ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean),
    Case("drop_loadmeas_fcs", "BUS_DROP 0x138 LoadMeas_Fcs 100 % 1 s", fiu(BUS_DROP, 0x138),
         ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean),
    Case("drop_ecs_status", "BUS_DROP 0x040 ECS_Status 100 % 1 s", fiu(BUS_DROP, 0x040),
         ems_bit("DegradedEcs"), "EMS_Status.DegradedEcs", ems_clean),
    Case("drop_ems_heartbeat", "BUS_DROP 0x050 EMS_Heartbeat 100 % 1 s", fiu(BUS_DROP, 0x050),
         safe_state, "SSPC watchdog safe state", follows),
    Case("drop_sspc_cmd_cab", "BUS_DROP 0x010 EMS_SspcCmdCab 100 % 1 s (cards hold the last command)",
         fiu(BUS_DROP, 0x010), None, "tolerated", None, check=no_safe_state),
    Case("drop_loadmeas_ecs_30pct", "BUS_DROP 0x137 LoadMeas_Ecs 30 % 2 s (E2E OkSomeLost)",
         fiu(BUS_DROP, 0x137, 0, 300, 2.0), None, "tolerated", ems_clean),
    # delayed frames
    Case("delay_epgs_200ms", "BUS_DELAY 0x020 by 200 ms for 1.5 s", fiu(BUS_DELAY, 0x020, 0, 200, 1.5),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("delay_heartbeat_60ms", "BUS_DELAY 0x050 by 60 ms (below the 100 ms watchdog) 1 s",
         fiu(BUS_DELAY, 0x050, 0, 60), None, "tolerated (no watchdog trip)", None, check=no_safe_state),
    Case("delay_heartbeat_300ms", "BUS_DELAY 0x050 by 300 ms for 1.5 s", fiu(BUS_DELAY, 0x050, 0, 300, 1.5),
         safe_state, "SSPC watchdog safe state", follows),
    # corrupted frames (the E2E CRC catches every flip)
    Case("corrupt_epgs_status", "BUS_CORRUPT 0x020 mask 0x0101 100 % 1 s", fiu(BUS_CORRUPT, 0x020, 0, 0x0101),
         ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean),
    Case("corrupt_sspc_ips_state", "BUS_CORRUPT 0x031 mask 0x0010 100 % 1 s", fiu(BUS_CORRUPT, 0x031, 0, 0x0010),
         ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean),
    Case("corrupt_ecs_status", "BUS_CORRUPT 0x040 mask 0x8000 100 % 1 s", fiu(BUS_CORRUPT, 0x040, 0, 0x8000),
         ems_bit("DegradedEcs"), "EMS_Status.DegradedEcs", ems_clean),
    Case("corrupt_loadmeas_ecs_50pct", "BUS_CORRUPT 0x137 mask 0x0001 50 % 1 s",
         fiu(BUS_CORRUPT, 0x137, 50, 0x0001), ems_bit("DegradedSspc"), "EMS_Status.DegradedSspc", ems_clean,
         detect_limit_s=1.0),
    Case("corrupt_ems_heartbeat", "BUS_CORRUPT 0x050 mask 0x0001 100 % 1 s", fiu(BUS_CORRUPT, 0x050, 0, 1),
         safe_state, "SSPC watchdog safe state", follows),
    Case("corrupt_sspc_cmd_ips", "BUS_CORRUPT 0x011 mask 0xFFFF 100 % 1 s (plant rejects, holds last)",
         fiu(BUS_CORRUPT, 0x011, 0, 0xFFFF), None, "rejected by the plant's E2E", None, check=ips_never_below_half),
    # replayed frames
    Case("replay_epgs_age5", "BUS_REPLAY 0x020 the frame 5 back, 50 % 1 s (counter out of sequence)",
         fiu(BUS_REPLAY, 0x020, 50, 5), ems_bit("DegradedGen"), "EMS_Status.DegradedGen", ems_clean,
         detect_limit_s=1.0),
    Case("replay_epgs_age5_all", "BUS_REPLAY 0x020 the frame 5 back, 100 % 1 s (= a 50 ms delay: one jump, then in sequence)",
         fiu(BUS_REPLAY, 0x020, 100, 5), None, "E2E sees one jump only; tolerated", ems_clean),
    Case("replay_epgs_age15", "BUS_REPLAY 0x020 the frame 15 back, 50 % 1 s (counter-aligned: Profile 11 cannot see it)",
         fiu(BUS_REPLAY, 0x020, 50, 15), None, "undetectable by E2E Profile 11 (150 ms old data)", None),
    Case("replay_sspc_cmd_cab", "BUS_REPLAY 0x010 the frame 3 back, 100 % 1 s (plant rejects)",
         fiu(BUS_REPLAY, 0x010, 0, 3), None, "rejected by the plant's E2E", None),
    # bus-off and babbling
    Case("bus_off_ems", "BUS_OFF_NODE of the node sending 0x050 (EMS) 1 s, recovery at expiry",
         fiu(BUS_OFF_NODE, 0x050), safe_state, "SSPC watchdog safe state", follows),
    Case("bus_off_plant", "BUS_OFF_NODE of the node sending 0x020 (plant) 1 s",
         fiu(BUS_OFF_NODE, 0x020), ems_bit("DegradedGen", "DegradedSspc", "DegradedEcs"),
         "EMS_Status.DegradedGen+Sspc+Ecs", ems_clean),
    Case("babbling_0x000_full", "BABBLING 0x000 at 100 % of the bus 1 s (starves every frame)",
         fiu(BABBLING, 0x000, 0, 1000, ack_timeout=2.5), any_of(ems_bit("EmsDegraded"), safe_state),
         "EMS_Status degraded / watchdog, seen when the bus frees", all_of(ems_clean, follows),
         detect_limit_s=1.5),  # nothing reaches the bus (or the monitor) while the babbler holds it
    Case("babbling_0x001_25pct", "BABBLING 0x001 at 25 % of the bus 2 s",
         fiu(BABBLING, 0x001, 0, 250, 2.0), None, "tolerated", None, check=no_safe_state),
    Case("babbling_spoof_0x010", "BABBLING 0x010 (EMS_SspcCmdCab id, 0xFF data) at 10 % 1 s",
         fiu(BABBLING, 0x010, 0, 100), None, "rejected by the plant's E2E", None),
    # plant faults at the plant's nodes
    Case("sensor_stuck_fcs", "SENSOR_STUCK LoadMeas_Fcs 1 s", fiu(SENSOR_STUCK, 0, 8, 0, applier=APPLIER_PLANT),
         None, "undetectable without plausibility checks", None),
    Case("sensor_drift_bus_voltage", "SENSOR_DRIFT bus voltage +10 %/s 1.5 s",
         fiu(SENSOR_DRIFT, 0, 12, 100, 1.5, applier=APPLIER_PLANT), envelope_bad,
         "HVDC_BusStatus.BusEnvelope", envelope_ok, detect_limit_s=1.0),
    Case("sensor_noise_bus_voltage", "SENSOR_NOISE bus voltage +-12 % 1 s",
         fiu(SENSOR_NOISE, 0, 12, 120, applier=APPLIER_PLANT), envelope_bad,
         "HVDC_BusStatus.BusEnvelope", envelope_ok),
    Case("sensor_drift_gen_current", "SENSOR_DRIFT generator current (CAN) +20 %/s 1 s",
         fiu(SENSOR_DRIFT, 0, 11, 200, applier=APPLIER_PLANT), None, "tolerated (EMS uses the analog channel)", None),
    Case("sensor_noise_ips_zone1", "SENSOR_NOISE LoadMeas_IpsZone1 +-50 % 1 s",
         fiu(SENSOR_NOISE, 0, 4, 500, applier=APPLIER_PLANT), None, "tolerated", None),
    Case("sensor_drift_fcs_down", "SENSOR_DRIFT LoadMeas_Fcs -50 %/s 1 s",
         fiu(SENSOR_DRIFT, 0, 8, 0x8000 | 500, applier=APPLIER_PLANT), None, "tolerated", None),
    Case("sspc_stuck_closed_equip", "SSPC_STUCK_CLOSED ch 0 EQUIP_FURN 1 s",
         fiu(SSPC_STUCK_CLOSED, 0, 0, applier=APPLIER_PLANT), signal_is("SSPC_CabState", "EquipFurnState", 6),
         "SSPC_CabState FAIL_CLOSED", signal_not("SSPC_CabState", "EquipFurnState", 6),
         check=stays_at("SSPC_CabState", "EquipFurnActual", 100)),
    Case("sspc_stuck_open_ips_zone1", "SSPC_STUCK_OPEN ch 4 IPS_ZONE1 1 s",
         fiu(SSPC_STUCK_OPEN, 0, 4, applier=APPLIER_PLANT), signal_is("SSPC_IpsState", "IpsZone1State", 5),
         "SSPC_IpsState FAIL_OPEN", signal_not("SSPC_IpsState", "IpsZone1State", 5),
         check=stays_at("SSPC_IpsState", "IpsZone1Actual", 0)),
    Case("sspc_stuck_closed_fcs", "SSPC_STUCK_CLOSED ch 8 FCS (essential) 1 s",
         fiu(SSPC_STUCK_CLOSED, 0, 8, applier=APPLIER_PLANT), signal_is("SSPC_EssState", "FcsState", 6),
         "SSPC_EssState FAIL_CLOSED", signal_not("SSPC_EssState", "FcsState", 6)),
    Case("sspc_stuck_open_fcs", "SSPC_STUCK_OPEN ch 8 FCS (essential, in the engine: its load is cut) 0.5 s",
         fiu(SSPC_STUCK_OPEN, 0, 8, 0, 0.5, applier=APPLIER_PLANT), signal_is("SSPC_EssState", "FcsState", 5),
         "SSPC_EssState FAIL_OPEN", signal_not("SSPC_EssState", "FcsState", 5),
         critical_exempt=("Fcs",)),
    Case("ecs_cannot_reduce", "ECS_CANNOT_REDUCE 2 s", fiu(ECS_CANNOT_REDUCE, 0, 0, 0, 2.0, applier=APPLIER_PLANT),
         signal_is("ECS_Status", "EcsStallMarginLow", 1), "ECS_Status.EcsStallMarginLow",
         signal_is("ECS_Status", "EcsStallMarginLow", 0), check=ecs_floor_respected),
    # physical faults in the plant's engine
    Case("gen_fail_0s5", "GEN_FAIL 0.5 s: the only generator off line (blackout), then re-excited by its GCU",
         fiu(GEN_FAIL, 0, 0, 0, 0.5, applier=APPLIER_PLANT), all_of(signal_is("EPGS_Status", "GenTripped", 1), envelope_bad),
         "EPGS_Status.GenTripped + HVDC_BusStatus.BusEnvelope",
         all_of(signal_is("EPGS_Status", "GenTripped", 0), envelope_ok), recovery_s=2.0,
         critical_exempt=tuple(ESS)),
    Case("gen_derate_50pct", "GEN_DERATE 50 % 1 s (a 120 kW current limit: above what the EMS lets the loads draw)",
         fiu(GEN_DERATE, 0, 0, 500, 1.0, applier=APPLIER_PLANT), signal_is("EPGS_Status", "GenDerated", 1),
         "EPGS_Status.GenDerated", signal_is("EPGS_Status", "GenDerated", 0)),
    Case("load_overdraw_avionics", "LOAD_OVERDRAW avionics 1.5 x (3 kW on its 2.5 kW channel) 1 s",
         fiu(LOAD_OVERDRAW, 0, 10, 500, 1.0, applier=APPLIER_PLANT), load_above("LoadMeas_Avionics", 2.8),
         "LoadMeas_Avionics.Power > 2.8 kW", load_below("LoadMeas_Avionics", 2.2)),
    # spoofed and hostile traffic
    Case("spoof_ips_cmd_bad_crc", "spoofed EMS_SspcCmdIps (IPS off) with a bad CRC, 100 Hz 1 s",
         spoof_ips_bad_crc, None, "rejected by the plant's E2E", None, check=ips_never_below_half),
    Case("spoof_ips_cmd_old_counter", "spoofed EMS_SspcCmdIps (IPS off), good CRC, repeated counter, 100 Hz 1 s",
         spoof_ips_old_counter, None, "rejected by the plant's E2E", None, check=ips_never_below_half),
    Case("spoof_heartbeat_during_bus_off", "EMS bus-off 1 s while a spoofer sends EMS_Heartbeat with a bad CRC",
         spoof_heartbeat_during_bus_off, safe_state, "SSPC watchdog safe state", follows),
    Case("hostile_lines", "garbage, 2 MB without '>', malformed commands from raw TCP clients",
         hostile_lines, None, "clients cut off, bus unharmed", None, check=frames_keep_flowing),
    Case("random_frames", "2000 random frames on random ids in 1 s", random_frames, None, "tolerated",
         any_of(ems_clean)),
]


# --- node faults (run B) ---------------------------------------------------------------

def ems_freeze(seconds):
    def inject(rig):
        t = rig.now()
        rig.ems.signal(signal.SIGSTOP)
        time.sleep(seconds)
        rig.ems.signal(signal.SIGCONT)
        return t, rig.now()

    return inject


def ems_kill_restart(rig):
    t = rig.now()
    rig.ems.p.kill()
    rig.ems.p.wait(5)
    time.sleep(FAULT_S)
    rig.start_ems()
    return t, rig.now()


def ems_term_restart(rig):
    t = rig.now()
    rig.ems.stop()
    rig.start_ems()
    return t, rig.now()


def plant_restart(rig):
    t = rig.now()
    rig.plant.p.kill()
    rig.plant.p.wait(5)
    time.sleep(0.5)
    rig.start_plant()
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
         ems_clean, recovery_s=5.0),
]


# --- the runner ------------------------------------------------------------------------

def critical_errors(rig, a, b, exempt=()):
    errs = []
    for t, d in rig.decoded("SSPC_EssState", a, b):
        for c in ESS:
            if c in exempt:
                continue
            if d[f"{c}Actual"] < 100 or d[f"{c}State"] not in (1, 6):
                errs.append(f"critical {c} at {d[f'{c}Actual']} % state {d[f'{c}State']} at {rig.rel(t):.3f} s")
                return errs
    for t, d in rig.decoded("EMS_Status", a, b):
        if d["CriticalViolations"] != 0:
            return [f"EMS_Status.CriticalViolations {d['CriticalViolations']} at {rig.rel(t):.3f} s"]
    return errs


def run_case(rig: Rig, case: Case) -> Result:
    res = Result(case.name, case.what, detect_by=case.detect_by)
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
            if case.recover(rig, t_end, rig.now()) is not None:
                break
            time.sleep(0.1)
        rig.sleep_until(min(rig.now() + 0.2, limit))
    else:
        rig.sleep_until(t_end + 0.4)
    t_to = rig.now()
    res.end = t_to
    if case.detect is not None:
        d = case.detect(rig, t_inj, t_to)
        res.detected = rig.rel(d)
        if d is None:
            res.errors.append(f"not detected ({case.detect_by})")
        elif d - t_inj > case.detect_limit_s:
            res.errors.append(f"detected after {d - t_inj:.3f} s > {case.detect_limit_s} s")
    if case.recover is not None:
        r = case.recover(rig, t_end, t_to)
        res.recovered = rig.rel(r)
        if r is None:
            res.errors.append(f"not recovered within {case.recovery_s} s of the fault's end")
    else:
        res.recovered = rig.rel(t_end)
    res.errors += critical_errors(rig, t_inj - 0.05, t_to, case.critical_exempt)
    bad_env = rig.last("HVDC_BusStatus", lambda d: d["BusEnvelope"] != 0, t_inj, t_to)
    if bad_env is not None and bad_env > t_end + ENVELOPE_RECOVERY_S:
        res.errors.append(f"bus outside its normal envelope at {rig.rel(bad_env):.3f} s, "
                          f"{bad_env - t_end:.2f} s after the fault ended")
    if case.check is not None:
        res.errors += case.check(rig, t_inj, t_end, t_to)
    for p in (rig.hub, rig.ems, rig.plant):
        if p is not None and not p.alive():  # no hub in vcan mode
            res.errors.append(f"{p.name} exited with {p.p.returncode}")
    res.passed = not res.errors
    return res


def campaign(rig: Rig, cases: list[Case], baseline_s: float = 2.0,
             slice_prefix: str = "", settle_s: float | None = None) -> tuple[list[Result], dict]:
    """`settle_s`: the baseline window starts that long after the rig is up (default: 1 s
    after the rig's start, before its processes started)."""
    rig.start()
    try:
        b_from = rig.t0 + 1.0
        if settle_s is not None:
            time.sleep(settle_s)
            b_from = rig.now()
        time.sleep(baseline_s)
        t = rig.now()
        results = []
        base = Result("baseline", f"no fault, {baseline_s} s", injected=0.0, detect_by="-")
        base.errors = critical_errors(rig, b_from, t)
        deg = rig.first("EMS_Status", lambda d: d["EmsDegraded"] == 1, b_from, t)
        if deg is not None:
            base.errors.append(f"EMS degraded without a fault at {rig.rel(deg):.3f} s")
        base.passed = not base.errors
        results.append(base)
        for c in cases:
            results.append(run_case(rig, c))
    finally:
        rec = rig.stop()
        rec["plant_json"] = _plant_json(rig.out)
    for r in results:
        if not r.passed and r.injected is not None:
            candump_slice(rig.out / "can.log", rig.t0 + r.injected - 0.5, (r.end or rig.now()) + 0.5,
                          ARTIFACTS / f"{slice_prefix}{r.name}.log")
    return results, rec


def _plant_json(out):
    try:
        p = json.loads((out / "plant.json").read_text())
        return {k: p.get(k) for k in ("commands_accepted", "commands_rejected", "watchdog_trips")}
    except (OSError, ValueError):
        return None


def write_table(all_results: dict[str, tuple[list[Result], dict]], stem: str = "fault_campaign",
                title: str = "Fault campaign", notes: list[str] | None = None):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    lines = [f"# {title}", "",
             "Times in s since the run's start (wall clock, real time). detect ms: from the injection "
             "to the detection; fault ms: how long the fault lasted; recover ms: from the fault's end to "
             "the recovery.", "", *(notes or [])]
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
                        f"hub FIU counters {rec['faults']}; exit codes {rec['codes']}")
        lines += [f"## {run}", "", recorder, "",
                  "| case | fault | injected at | detected at | recovered at | detect ms | fault ms | recover ms | detected by | pass |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in results:
            def f(x):
                return "-" if x is None else f"{x:.3f}"
            def ms(a, b):
                return "-" if a is None or b is None else f"{1000 * (b - a):.0f}"
            lines.append(f"| {r.name} | {r.what} | {f(r.injected)} | {f(r.detected)} | {f(r.recovered)} | "
                         f"{ms(r.injected, r.detected)} | {ms(r.injected, r.fault_end)} | {ms(r.fault_end, r.recovered)} | "
                         f"{r.detect_by} | {'PASS' if r.passed else 'FAIL: ' + '; '.join(r.errors)} |")
        lines.append("")
        js[run] = {"recorder": rec, "cases": [r.__dict__ for r in results]}
    (ARTIFACTS / f"{stem}.md").write_text("\n".join(lines) + "\n")
    (ARTIFACTS / f"{stem}.json").write_text(json.dumps(js, indent=1, default=str))


_RESULTS: dict[str, tuple[list[Result], dict]] = {}


def _run(name, aea_bin, dbc_path, tmp_path_factory, cases, sim_s):
    if name not in _RESULTS:
        out = tmp_path_factory.mktemp(name)
        rig = Rig(aea_bin, dbc_path, out, until_s=150.0 + sim_s)
        _RESULTS[name] = campaign(rig, cases)
        write_table(_RESULTS)
    return _RESULTS[name]


@pytest.fixture(scope="module")
def run_a(aea_bin, dbc_path, tmp_path_factory):
    return _run("run_a_bus_and_plant_faults", aea_bin, dbc_path, tmp_path_factory, CASES_A, 400.0)


@pytest.fixture(scope="module")
def run_b(aea_bin, dbc_path, tmp_path_factory):
    return _run("run_b_node_faults", aea_bin, dbc_path, tmp_path_factory, CASES_B, 400.0)


def _result(results, name):
    return next(r for r in results if r.name == name)


@pytest.mark.parametrize("name", ["baseline"] + [c.name for c in CASES_A])
def test_bus_and_plant_fault(run_a, name):
    r = _result(run_a[0], name)
    assert r.passed, f"{name}: {r.errors} (candump: hil_tests/artifacts/{name}.log)"


@pytest.mark.parametrize("name", ["baseline"] + [c.name for c in CASES_B])
def test_node_fault(run_b, name):
    r = _result(run_b[0], name)
    assert r.passed, f"{name}: {r.errors} (candump: hil_tests/artifacts/{name}.log)"


@pytest.mark.parametrize("run", ["a", "b"])
def test_recorder_missed_nothing_while_faults_ran(run, run_a, run_b):
    rec = (run_a if run == "a" else run_b)[1]
    assert rec["can_log_lines"] == rec["hub_frames"] == rec["recorded"], rec
    assert rec["tap_drops"] == 0, rec
    assert rec["codes"]["hub"] == 0, rec
