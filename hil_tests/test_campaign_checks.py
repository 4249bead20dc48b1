"""The campaign's mechanism checks can fail: each one against a synthetic bus (frames put
straight into a `faultrig.Rig` that is never started), once with a plant that behaves and
once with a plant that does not. No processes, no real time."""

from __future__ import annotations

import pytest

import campaign
from aea_hil import contract as k
from aea_hil.contract import IPS
from e2e import e2e_protect
from faultrig import Rig

PERIOD_S = 0.01
SPOOF_FROM, SPOOF_TO, END = 0.3, 0.6, 1.0


def _protected(name: str, values: dict, counter: int) -> bytes:
    msg = k.message(name)
    data = bytearray(msg.encode({"E2E_Crc": 0, "E2E_Counter": 0, "E2E_DataIdNibble": 0, **values}, strict=False))
    return e2e_protect(k.e2e_data_id(name), data, counter)


def _bus(tmp_path, spoof: bool, obey: bool, count: bool) -> Rig:
    """The EMS commands every IPS channel at 100 % every 10 ms; a spoofer sends the same
    command at 0 % with a bad CRC between SPOOF_FROM and SPOOF_TO (`spoof`); the IPS card
    reports every 10 ms, obeying the spoofed frames (`obey`) or not, counting them as
    refused (`count`) or not."""
    rig = Rig("aea", tmp_path, until_s=0.0)
    rig.t0 = 0.0
    frames = []
    actual, refused = 100, 0
    for i in range(int(END / PERIOD_S)):
        t = i * PERIOD_S
        frames.append((t, k.ID.EMS_SspcCmdIps, _protected("EMS_SspcCmdIps", {f"{c}Supply": 100 for c in IPS}, i)))
        actual = 100
        if spoof and SPOOF_FROM <= t < SPOOF_TO:
            bad = bytearray(_protected("EMS_SspcCmdIps", {f"{c}Supply": 0 for c in IPS}, i + 1))
            bad[0] ^= 0x5A
            frames.append((t + 0.002, k.ID.EMS_SspcCmdIps, bytes(bad)))
            refused += 1 if count else 0
            actual = 0 if obey else 100
        state = {f"{c}State": int(k.SspcState.ON) for c in IPS} | {f"{c}Actual": actual for c in IPS}
        state["IpsCmdRejected"] = refused % 256
        frames.append((t + 0.008, k.ID.SSPC_IpsState, _protected("SSPC_IpsState", state, i)))
    for f in sorted(frames):
        rig.frames.append(f)
        rig.times.append(f[0])
    return rig


def _run(check, rig):
    return check(rig, SPOOF_FROM, SPOOF_TO, END)


def test_a_plant_that_refuses_and_holds_passes(tmp_path):
    rig = _bus(tmp_path, spoof=True, obey=False, count=True)
    assert _run(campaign.plant_e2e("EMS_SspcCmdIps", at_least=20), rig) == []
    assert any("plant refused 30" in n and "'WRONG_CRC': 30" in n for n in rig.notes), rig.notes


def test_a_card_that_obeys_a_refused_frame_fails(tmp_path):
    errs = _run(campaign.card_follows_accepted("EMS_SspcCmdIps"), _bus(tmp_path, spoof=True, obey=True, count=True))
    assert errs and "not from any EMS_SspcCmdIps a receiver accepts" in errs[0], errs


def test_a_plant_whose_counter_did_not_rise_fails(tmp_path):
    errs = _run(campaign.refused_by_plant("EMS_SspcCmdIps"), _bus(tmp_path, spoof=True, obey=False, count=False))
    assert errs == ["the plant refused 0 EMS_SspcCmdIps frames, the receiver model on the bus 30 {'WRONG_CRC': 30}"]


def test_a_fault_that_never_reached_the_receiver_fails(tmp_path):
    errs = _run(campaign.refused_by_plant("EMS_SspcCmdIps", at_least=1), _bus(tmp_path, spoof=False, obey=False,
                                                                              count=False))
    assert errs and "the fault missed the receiver" in errs[0], errs


def test_a_counter_missing_from_the_dbc_fails_loudly(tmp_path, monkeypatch):
    monkeypatch.setitem(k.REJECT_COUNTERS, "EMS_SspcCmdIps", ("SSPC_IpsState", "NoSuchCounter"))
    rig = _bus(tmp_path, spoof=True, obey=False, count=True)
    with pytest.raises(k.ContractError, match="SSPC_IpsState has no signal NoSuchCounter"):
        _run(campaign.refused_by_plant("EMS_SspcCmdIps"), rig)
    # Inside a case's checks it becomes that case's error, never a pass.
    errs = _run(campaign.checks(campaign.refused_by_plant("EMS_SspcCmdIps")), rig)
    assert errs == ["check: ContractError: aea.dbc: SSPC_IpsState has no signal NoSuchCounter"]


def test_a_slow_spoofer_must_have_every_frame_refused(tmp_path):
    """Test equipment that sent 30 of its 100 frames (Python under emulation): a check asking
    for 50 refusals asks for all 30 it sent, and passes only because all were refused."""
    rig = _bus(tmp_path, spoof=True, obey=False, count=True)
    rig.spoofed = {"EMS_SspcCmdIps": 30}
    assert _run(campaign.refused_by_plant("EMS_SspcCmdIps", at_least=50), rig) == []
    rig.spoofed = {"EMS_SspcCmdIps": 31}  # one frame sent that the receiver never saw
    errs = _run(campaign.refused_by_plant("EMS_SspcCmdIps", at_least=50), rig)
    assert errs == ["only 30 EMS_SspcCmdIps frames to refuse (< 31): the fault missed the receiver"], errs


def test_a_spoofer_too_slow_to_test_fails(tmp_path):
    rig = _bus(tmp_path, spoof=True, obey=False, count=True)
    rig.spoofed = {"EMS_SspcCmdIps": campaign.SPOOF_MIN_FRAMES - 1}
    errs = _run(campaign.refused_by_plant("EMS_SspcCmdIps", at_least=50), rig)
    assert errs and "too few to test the receiver" in errs[0], errs


def test_a_spoofer_at_its_rate_is_held_to_the_minimum(tmp_path):
    """The spoofer sent all 100 but only 30 reached the receiver: 50 are asked for, not 30."""
    rig = _bus(tmp_path, spoof=True, obey=False, count=True)
    rig.spoofed = {"EMS_SspcCmdIps": 100}
    errs = _run(campaign.refused_by_plant("EMS_SspcCmdIps", at_least=50), rig)
    assert errs == ["only 30 EMS_SspcCmdIps frames to refuse (< 50): the fault missed the receiver"], errs
