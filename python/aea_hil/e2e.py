"""AUTOSAR E2E Profile 11 as aea.dbc specifies it (its CM_ "E2E PROTECTION"), written here
from the specification, independently of the Rust `can_dbc::e2e`: the sending side (to
forge frames), the check, and a model of a receiver, used to predict from the recorded bus
which frames a node's receiver refuses.

    >>> data = e2e_protect(0xA11, bytearray(6), 3)
    >>> e2e_ok(0xA11, data), Receiver(0xA11).check(data)
    (True, 'OK')
"""

from __future__ import annotations

COUNTER_MODULO = 15  # the alive counter runs 0..14
MAX_DELTA_COUNTER = 3  # the rig's receivers accept up to two lost frames (OkSomeLost)
USABLE = ("OK", "OK_SOME_LOST")


def crc8_p11(data: bytes) -> int:
    """CRC-8 SAE J1850 as AUTOSAR E2E Profile 11 (poly 0x1D, init 0, no final XOR)."""
    crc = 0x00
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def _crc(data_id: int, data: bytes) -> int:
    return crc8_p11(bytes([data_id & 0xFF, 0x00]) + bytes(data[1:]))


def e2e_ok(data_id: int, data: bytes) -> bool:
    """CRC, data-ID nibble and counter range right (what a receiver accepts, sequence aside)."""
    return (len(data) >= 2 and data[0] == _crc(data_id, data) and data[1] >> 4 == (data_id >> 8) & 0x0F
            and data[1] & 0x0F < COUNTER_MODULO)


def e2e_protect(data_id: int, payload: bytearray, counter: int) -> bytes:
    payload[1] = (counter % COUNTER_MODULO) | (((data_id >> 8) & 0x0F) << 4)
    payload[0] = _crc(data_id, payload)
    return bytes(payload)


def counter_of(data: bytes) -> int:
    return data[1] & 0x0F


class Receiver:
    """A Profile 11 receiver: `check(frame)` -> 'OK', 'OK_SOME_LOST', 'REPEATED',
    'WRONG_SEQUENCE' or 'WRONG_CRC'. It resynchronises on every frame with a good CRC but
    a repeated one (AUTOSAR's behaviour), so the frame after a jump is in sequence again."""

    def __init__(self, data_id: int, max_delta: int = MAX_DELTA_COUNTER, last_counter: int | None = None):
        self.data_id, self.max_delta, self.last = data_id, max_delta, last_counter

    def check(self, data: bytes) -> str:
        if not e2e_ok(self.data_id, data):
            return "WRONG_CRC"
        c = counter_of(data)
        if self.last is None:
            status = "OK"
        else:
            d = (c - self.last) % COUNTER_MODULO
            status = ("REPEATED" if d == 0 else "OK" if d == 1 else
                      "OK_SOME_LOST" if d <= self.max_delta else "WRONG_SEQUENCE")
        if status != "REPEATED":
            self.last = c
        return status
