"""The CAN contract as the Python side sees it: `can_dbc/aea.dbc`, loaded once with cantools.

Which file: `$AEA_DBC` if set (hil_tests sets it to the checkout's `can_dbc/aea.dbc`), else
the copy installed with this package (`aea_hil/aea.dbc`, a symbolic link to
`can_dbc/aea.dbc` in the repository, copied as a file by `pip install ./python`).

Every identifier, fault kind, acknowledgement status, applier, SSPC state and channel the
tests use comes from here, read from the DBC by name, so that a change of the contract is
one edit of `aea.dbc` and never a literal to hunt down in the tests:

    >>> from aea_hil.contract import ID, FaultKind, AckStatus, Applier, SspcState, CAB
    >>> hex(ID.TEST_FaultCmd), FaultKind.BUS_DROP.value, AckStatus.ACCEPTED.value
    ('0x7d0', 2, 0)
    >>> Applier.PLANT.value, SspcState.FAIL_CLOSED.value, CAB
    (2, 6, ['EquipFurn', 'IntLights', 'Ife'])

A name the DBC does not have raises `ContractError` naming the message or the signal, so
that a check written against a signal another branch adds fails loudly, never silently.

Channels: the SSPC load channels in their contract order (`docs/channels.md`), the index
being the channel number `TEST_FaultCmd.FaultTarget` carries. Read from the DBC twice and
cross-checked at import: the `LoadMeas_<Channel>` messages in identifier order, the
`<Channel>Actual` signals of the three SSPC card states in identifier order, and
`VAL_TABLE_ SspcChannel` where the DBC has it.
"""

from __future__ import annotations

import enum
import os
import pathlib
import re

import cantools


def dbc_path() -> pathlib.Path:
    """The DBC this module reads: `$AEA_DBC`, else the copy installed with the package."""
    env = os.environ.get("AEA_DBC")
    return pathlib.Path(env) if env else pathlib.Path(__file__).resolve().parent / "aea.dbc"


DBC_PATH = dbc_path()
if not DBC_PATH.is_file():
    raise FileNotFoundError(f"{DBC_PATH}: no such DBC (set AEA_DBC=/path/to/can_dbc/aea.dbc)")
DB = cantools.database.load_file(str(DBC_PATH), strict=True)


class ContractError(LookupError):
    """A message, signal or value table the tests need is not in aea.dbc."""


def message(name: str):
    """The cantools message `name` of aea.dbc."""
    try:
        return DB.get_message_by_name(name)
    except KeyError:
        raise ContractError(f"aea.dbc has no message {name}") from None


def signal(msg_name: str, sig_name: str):
    """The cantools signal `msg_name.sig_name` of aea.dbc."""
    try:
        return message(msg_name).get_signal_by_name(sig_name)
    except KeyError:
        raise ContractError(f"aea.dbc: {msg_name} has no signal {sig_name}") from None


def has_signal(msg_name: str, sig_name: str) -> bool:
    try:
        signal(msg_name, sig_name)
        return True
    except ContractError:
        return False


def frame_id(name: str) -> int:
    return message(name).frame_id


def e2e_data_id(name: str) -> int:
    """The message's E2E data ID (attribute `E2EDataId`), 0 for an unprotected message."""
    attr = message(name).dbc.attributes.get("E2EDataId")
    return int(attr.value) if attr is not None else 0


def name_of(can_id: int) -> str | None:
    """The message name of an identifier, None for an id outside the contract."""
    try:
        return DB.get_message_by_frame_id(can_id).name
    except KeyError:
        return None


class _Ids:
    """`ID.EMS_Status` -> the frame id of EMS_Status."""

    def __getattr__(self, name: str) -> int:
        if name.startswith("__"):
            raise AttributeError(name)
        return frame_id(name)


ID = _Ids()


def _enum(cls_name: str, table: dict) -> type[enum.IntEnum]:
    if not table:
        raise ContractError(f"aea.dbc: no value table for {cls_name}")
    return enum.IntEnum(cls_name, [(str(n), int(v)) for v, n in sorted(table.items())])


def _choices(msg_name: str, sig_name: str) -> dict:
    ch = signal(msg_name, sig_name).choices
    if not ch:
        raise ContractError(f"aea.dbc: {msg_name}.{sig_name} has no VAL_ table")
    return ch


def _value_table(name: str) -> dict:
    t = DB.dbc.value_tables.get(name) if DB.dbc is not None else None
    if not t:
        raise ContractError(f"aea.dbc has no VAL_TABLE_ {name}")
    return t


FaultKind = _enum("FaultKind", _choices("TEST_FaultCmd", "FaultKind"))
AckStatus = _enum("AckStatus", _choices("FIU_FaultAck", "FaultAckStatus"))
Applier = _enum("Applier", _choices("FIU_FaultAck", "FaultApplier"))
SspcState = _enum("SspcState", _value_table("SspcState"))
EcsMode = _enum("EcsMode", _value_table("EcsMode"))
BusEnvelope = _enum("BusEnvelope", _choices("HVDC_BusStatus", "BusEnvelope"))
EmsState = _enum("EmsState", _choices("EMS_Heartbeat", "EmsState"))


# --- channels ---------------------------------------------------------------------------

_LOADMEAS = "LoadMeas_"
CARD_STATES = sorted((m for m in DB.messages if m.name.startswith("SSPC_") and m.name.endswith("State")),
                     key=lambda m: m.frame_id)


def _card_channels(msg) -> list[str]:
    return [s.name[: -len("Actual")] for s in msg.signals if s.name.endswith("Actual")]


CHANNELS: list[str] = [m.name[len(_LOADMEAS):] for m in sorted(
    (m for m in DB.messages if m.name.startswith(_LOADMEAS)), key=lambda m: m.frame_id)]
_by_cards = [c for m in CARD_STATES for c in _card_channels(m)]
if CHANNELS != _by_cards:
    raise ContractError(f"aea.dbc disagrees with itself on the channel order: LoadMeas_* {CHANNELS}, "
                        f"SSPC card states {_by_cards}")
Channel = enum.IntEnum("Channel", [(c, i) for i, c in enumerate(CHANNELS)])
N_CHANNELS = len(CHANNELS)


def _upper_snake(camel: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "_", camel).upper()


# The channel numbers themselves, where aea.dbc states them (VAL_TABLE_ SspcChannel): the
# same order, or the import fails.
if DB.dbc is not None and DB.dbc.value_tables.get("SspcChannel"):
    _table = {int(v): str(n) for v, n in DB.dbc.value_tables["SspcChannel"].items()}
    if _table != {i: _upper_snake(c) for i, c in enumerate(CHANNELS)}:
        raise ContractError(f"aea.dbc: VAL_TABLE_ SspcChannel {_table} disagrees with the channel order {CHANNELS}")

# The channels of each card, by the card's state message.
CARD_CHANNELS: dict[str, list[str]] = {m.name: _card_channels(m) for m in CARD_STATES}
CAB = CARD_CHANNELS["SSPC_CabState"]
IPS = CARD_CHANNELS["SSPC_IpsState"]
ESS = CARD_CHANNELS["SSPC_EssState"]


def card_of(channel: str) -> str:
    """The state message of the card that carries `channel`."""
    return next(card for card, chans in CARD_CHANNELS.items() if channel in chans)


def loadmeas(channel: str) -> str:
    return _LOADMEAS + channel


# The sensor targets of TEST_FaultCmd beyond the channels (SENSOR_* kinds): the plant's
# FaultTarget numbering (`aea_rig::plant_faults`, TARGET_GEN_CURRENT / TARGET_BUS_VOLTAGE)
# puts the generator current and the bus voltage right after the last channel. Taken from
# a VAL_ table of FaultTarget when aea.dbc has one.
def _sensor_targets() -> tuple[int, int]:
    ch = signal("TEST_FaultCmd", "FaultTarget").choices or {}
    by_name = {str(n): int(v) for v, n in ch.items()}
    if "GEN_CURRENT" in by_name and "BUS_VOLTAGE" in by_name:
        return by_name["GEN_CURRENT"], by_name["BUS_VOLTAGE"]
    return N_CHANNELS, N_CHANNELS + 1


TARGET_GEN_CURRENT, TARGET_BUS_VOLTAGE = _sensor_targets()
TARGET_ALL = 255  # FaultKind CLEAR: FaultTarget 255 clears every fault (CM_ BO_ TEST_FaultCmd)

# The plant's refusal counters of the EMS's command frames (8-bit, wrapping: E2E CRC error,
# repeated or wrong-sequence counter, out of range), by the command they count, as
# (state message that carries the counter, signal).
REJECT_COUNTERS: dict[str, tuple[str, str]] = {
    "EMS_SspcCmdCab": ("SSPC_CabState", "CabCmdRejected"),
    "EMS_SspcCmdIps": ("SSPC_IpsState", "IpsCmdRejected"),
    "EMS_EcsCmd": ("ECS_Status", "EcsCmdRejected"),
}


def supply_signals(cmd_msg: str) -> list[str]:
    """The per-channel supply signals of an SSPC command (`<Channel>Supply`)."""
    return [s.name for s in message(cmd_msg).signals if s.name.endswith("Supply")]


# The command message of each commanded card, from the DBC: the command whose
# `<Channel>Supply` signals are the card's channels.
CARD_COMMAND: dict[str, str] = {}
for _m in DB.messages:
    _chans = [s[: -len("Supply")] for s in supply_signals(_m.name)]
    for _card, _cc in CARD_CHANNELS.items():
        if _chans and _chans == _cc:
            CARD_COMMAND[_card] = _m.name


# --- names a test engineer writes -------------------------------------------------------

def fault_kind(name: str) -> FaultKind:
    """The FaultKind of a fault named as aea.dbc's VAL_ table spells it, in any case
    (`"gen_fail"`, `"GEN_FAIL"`); a name the DBC lacks raises `ContractError` listing the names."""
    try:
        return FaultKind[name.strip().upper()]
    except KeyError:
        known = ", ".join(k.name.lower() for k in FaultKind if k.name not in ("RESERVED", "CLEAR"))
        raise ContractError(f"aea.dbc: TEST_FaultCmd.FaultKind has no fault {name!r}; expected one of: {known}") from None


def fault_target(target: int | str) -> int:
    """`TEST_FaultCmd.FaultTarget` of a target: a number as is, else a channel by its DBC name
    in any case (`"Fcs"`, `"ips_zone1"`), `"gen_current"`, `"bus_voltage"` or `"all"` (255)."""
    if isinstance(target, int):
        return target
    key = target.strip().replace("_", "").lower()
    named = {c.lower(): i for i, c in enumerate(CHANNELS)}
    named.update({"gencurrent": TARGET_GEN_CURRENT, "busvoltage": TARGET_BUS_VOLTAGE, "all": TARGET_ALL})
    if key not in named:
        raise ContractError(f"aea.dbc: no fault target {target!r}; expected a number, a channel "
                            f"({', '.join(CHANNELS)}), gen_current, bus_voltage or all")
    return named[key]


def signal_path(spec: str):
    """The (cantools message, signal) of `"Message.Signal"` (`"EMS_Status.DegradedGen"`)."""
    msg_name, dot, sig_name = spec.partition(".")
    if not dot or not msg_name or not sig_name:
        raise ContractError(f"signal {spec!r}: expected MESSAGE.SIGNAL as in aea.dbc, e.g. EMS_Status.DegradedGen")
    return message(msg_name), signal(msg_name, sig_name)
