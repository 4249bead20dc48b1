"""The fault campaign's bus-independent cases on a kernel vcan (issue 8).

The same cases as `test_faults.py` (`campaign.py`: same injections, same criteria), on a rig without the
userspace hub: EMS and plant on `socketcan:IFACE`, python-can `interface="socketcan"` as
monitor and sender (`faultrig.Rig(..., can_iface=IFACE)`). Needs a kernel with vcan:
`scripts/vm/run-vm-tests.sh` runs it in its throw-away VM (Debian's stock kernel under
QEMU software emulation, ~20x slower) with AEA_CAN_SOCKETCAN=vcan0; skipped otherwise.

Bus-independent = the plant's node or engine applies the fault (applier PLANT), spoofed frames
from the test equipment, node faults (signals to the EMS and the plant processes). The
bus kinds (drop, delay, corrupt, replay, bus-off, babbling) and the hostile socketcand
clients are the userspace hub's: there is nothing to apply them on a kernel bus, so they
are reported as skipped with that reason.

One real-time run carries every case (plant faults, spoofs, then node faults); it writes
`hil_tests/artifacts/fault_campaign_socketcan.md` (and `.json`). The criteria are the
host's; their time limits are the host's in simulated time (see `_SimTimeLimits`).
The aea binary: the `aea_bin` fixture (AEA_BIN; guest-tests.sh passes the release build).

Environment: AEA_CAN_SOCKETCAN (the interface, e.g. vcan0), FAULT_CAMPAIGN=0 skips.
"""

from __future__ import annotations

import dataclasses
import os

import pytest

import campaign
from aea_hil.contract import ID
from faultrig import Rig

IFACE = os.environ.get("AEA_CAN_SOCKETCAN")

pytestmark = [
    pytest.mark.skipif(not IFACE, reason="needs a kernel vcan: set AEA_CAN_SOCKETCAN=vcan0 "
                       "(scripts/vm/run-vm-tests.sh does, inside a VM)"),
    pytest.mark.skipif(os.environ.get("FAULT_CAMPAIGN") == "0", reason="FAULT_CAMPAIGN=0"),
    pytest.mark.timeout(900),
    pytest.mark.campaign,
    pytest.mark.realtime,
    pytest.mark.vcan,
]

PLANT_CASES = ["sensor_stuck_fcs", "sensor_drift_bus_voltage", "sensor_noise_bus_voltage",
               "sensor_drift_gen_current", "sensor_noise_ips_parting", "sensor_drift_fcs_down",
               "sspc_stuck_closed_equip", "sspc_stuck_open_ips_zone1", "sspc_stuck_closed_fcs",
               "sspc_stuck_open_fcs", "ecs_cannot_reduce", "gen_fail_0s5", "gen_derate_50pct",
               "load_overdraw_avionics"]
SPOOF_CASES = ["spoof_ips_cmd_bad_crc", "spoof_ips_cmd_old_counter", "spoof_ecs_cmd_bad_crc", "random_frames"]
NODE_CASES = [c.name for c in campaign.CASES_B]
HUB_ONLY = {
    "spoof_heartbeat_during_bus_off": "needs BUS_OFF_NODE of the EMS, a fault the hub's FIU applies",
    "hostile_lines": "raw socketcand TCP clients: a protocol of the hub, not of a kernel bus",
    **{c.name: "a flood at 1 kHz or back to back, or a reaction within 1.5 ms of the EMS's frame: more than "
               "python keeps under the VM's software emulation (25-40 of 100 frames a second); run on the hub"
       for c in campaign.CASES_A
       if c.name.startswith(("spoof_ips_cmd_frozen_", "spoof_ips_cmd_continue_counter", "spoof_ips_cmd_replay"))},
}
VM_CASES = PLANT_CASES + SPOOF_CASES + NODE_CASES

# Limits under emulation. The plant's 1 ms loop cannot keep the wall clock under QEMU's
# software emulation (it skips deadlines and its simulated time falls behind: measured
# ~0.5 s of simulated time per wall second). The cases keep the host's limits, read as
# simulated time: each case's detection and recovery limits are multiplied by the wall
# seconds per simulated second the plant achieved during the baseline (EPGS_Status runs
# at 100 Hz of simulated time), at least 1, at most MAX_SCALE: slower than that, the
# machine is too slow for a real-time case to mean anything, and the cases fail. The
# envelope criterion (back in the normal band within 1 s of the fault's end) and the
# criteria's own thresholds (watchdog 100 ms, EMS silent 0.3 s) stay as on the host; the
# latency a card may take to follow an accepted command (`campaign.card_follows_accepted`)
# is scaled too (by MAX_SCALE for the baseline, measured before the scale is).
MAX_SCALE = 4.0


class _SimTimeLimits:
    """The cases with their limits scaled; `campaign` iterates it after the baseline."""

    def __init__(self, rig: Rig, cases: list[campaign.Case]):
        self.rig, self.cases, self.rtf, self.scale = rig, cases, None, None

    def __iter__(self):
        t1 = self.rig.now()
        t0 = t1 - BASELINE_S
        n = len(self.rig.decoded("EPGS_Status", t0, t1))
        self.rtf = n / 100.0 / (t1 - t0)
        self.scale = min(max(1.0 / self.rtf, 1.0), MAX_SCALE) if self.rtf > 0 else MAX_SCALE
        self.rig.time_scale = self.scale
        for c in self.cases:
            yield dataclasses.replace(c, detect_limit_s=round(c.detect_limit_s * self.scale, 3),
                                      recovery_s=round(c.recovery_s * self.scale, 3))


def _cases() -> list[campaign.Case]:
    by_name = {c.name: c for c in campaign.CASES_A + campaign.CASES_B}
    return [by_name[n] for n in VM_CASES]


# What the monitor reads (kernel filters): the messages the cases' criteria decode. The
# LoadMeas_* the criteria do not read and the 100 ms status frames nobody checks are left
# out: ~850 of the bus's ~1400 frames/s, so that the python monitor keeps up under
# emulation. The recorder check is then "every frame the kernel delivered to it".
MONITOR_IDS = [getattr(ID, m) for m in (
    "EMS_SspcCmdCab", "EMS_SspcCmdIps", "EMS_EcsCmd", "EPGS_Status", "HVDC_BusStatus", "SSPC_CabState",
    "SSPC_IpsState", "SSPC_EssState", "ECS_Status", "EMS_Heartbeat", "LoadMeas_IpsParting", "LoadMeas_Fcs",
    "LoadMeas_Avionics", "EMS_Status", "TEST_FaultCmd", "FIU_FaultAck")]

# The EMS's start-up under emulation: its first frames find stale inputs for ~0.5 s of
# board time while the plant's loop catches up; the baseline starts after that.
SETTLE_S, BASELINE_S = 5.0, 3.0

_RESULTS: dict = {}
RUN = "vcan_plant_spoof_and_node_faults"


@pytest.fixture(scope="module")
def vcan_run(aea_bin, tmp_path_factory):
    if RUN not in _RESULTS:
        out = tmp_path_factory.mktemp("vcan_faults")
        rig = Rig(aea_bin, out, until_s=150.0 + 300.0, can_iface=IFACE, monitor_ids=MONITOR_IDS)
        rig.time_scale = MAX_SCALE
        cases = _SimTimeLimits(rig, _cases())
        _RESULTS[RUN] = campaign.campaign(rig, cases, baseline_s=BASELINE_S, settle_s=SETTLE_S,
                                    slice_prefix="socketcan_")
        rtf = "-" if cases.rtf is None else f"{cases.rtf:.2f}"
        scale = "-" if cases.scale is None else f"{cases.scale:.2f}"
        _RESULTS[RUN][1]["sim_per_wall_s"] = cases.rtf
        campaign.write_table(_RESULTS, stem="fault_campaign_socketcan",
                       title=f"Fault campaign on a kernel {IFACE} (bus-independent cases)",
                       notes=[f"EMS and plant on socketcan:{IFACE}, no hub; python-can socketcan monitor "
                              f"(kernel stamps). The plant ran {rtf} s of simulated time per wall second during "
                              f"the baseline: the host's detection and recovery limits x {scale} "
                              f"(at most {MAX_SCALE}).",
                              "Not run here (the hub applies them): every bus kind of TEST_FaultCmd, "
                              + ", ".join(HUB_ONLY) + ".", ""])
    return _RESULTS[RUN]


def _result(results, name):
    return next(r for r in results if r.name == name)


@pytest.mark.parametrize("name", ["baseline"] + VM_CASES)
def test_fault_on_kernel_vcan(vcan_run, name):
    r = _result(vcan_run[0], name)
    assert r.passed, f"{name}: {r.errors} (candump: hil_tests/artifacts/socketcan_{name}.log)"


_BUS_CASES = [c.name for c in campaign.CASES_A if c.name not in VM_CASES]


@pytest.mark.parametrize("name", _BUS_CASES)
def test_bus_fault_not_on_kernel_vcan(name):
    pytest.skip(HUB_ONLY.get(name, "a bus fault applied by the userspace hub's FIU (TEST_FaultCmd "
                                   "applier BUS); a kernel vcan has no fault-insertion unit"))


def test_monitor_recorded_every_frame_the_kernel_delivered(vcan_run):
    rec = vcan_run[1]
    assert rec["monitor_frames"] == rec["delivered"] == rec["can_log_lines"], rec
    assert rec["kernel_drops"] == 0, rec
