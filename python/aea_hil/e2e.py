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


# --- the guard against a second sender (mirror of can_dbc::e2e::guard) -------------------

BREAK_WINDOW_US = 500_000  # two pieces of evidence at most this far apart: a detection
QUIET_US = 500_000  # a latched channel opens on a good frame this long after the last evidence


class GuardedReceiver:
    """The rig's receivers (`can_dbc::e2e::guard::E2eGuard`, written here again from its
    rules): Profile 11 plus the message's cycle time and each frame's arrival time (us).

    - a good-CRC frame less than half a cycle after the last frame of the sequence is
      'TOO_EARLY'; a counter that advanced by d >= 2 sooner than (d - 1/2) cycles is
      'COUNTER_AHEAD', unless it follows a too-early frame's counter half a cycle after it
      (a sender catching up after a stall); neither enters the sequence;
    - a repeat, a wrong sequence, a too-early frame or a counter ahead are evidence; two
      within BREAK_WINDOW_US, or a repeat within half a cycle of the last frame, are a
      detection: `degraded`, and with `latch` every frame is 'LATCHED' until a good
      one comes QUIET_US after the last evidence. `suspects_last` says the detection may
      have followed a forged frame (the application falls back to the command before).

    `check(data, t_us)` -> 'OK', 'OK_SOME_LOST', 'REPEATED', 'WRONG_SEQUENCE', 'WRONG_CRC',
    'TOO_EARLY', 'COUNTER_AHEAD' or 'LATCHED'; the usable ones are `USABLE`.

        >>> rx = GuardedReceiver(0xA11, 10_000)
        >>> rx.check(e2e_protect(0xA11, bytearray(6), 3), 0)
        'OK'
        >>> rx.check(e2e_protect(0xA11, bytearray(6), 4), 1_000)
        'TOO_EARLY'
    """

    def __init__(self, data_id: int, cycle_us: int, latch: bool = True, max_delta: int = MAX_DELTA_COUNTER):
        self.data_id, self.cycle_us, self.latch, self.max_delta = data_id, max(1, int(cycle_us)), latch, max_delta
        self.last: tuple[int, int] | None = None  # (counter, t_us) of the sequence's last frame
        self.early: tuple[int, int] | None = None  # the latest too-early frame ahead by <= max_delta
        self.last_evidence: int | None = None
        self.latched = self.degraded = self.suspects_last = False
        self.detections = 0

    def min_gap_us(self, d: int) -> int:
        return (2 * max(d, 1) - 1) * self.cycle_us // 2

    def _evidence(self, t: int, conclusive: bool = False):
        second = self.last_evidence is not None and t - self.last_evidence <= BREAK_WINDOW_US
        if (second or conclusive) and not self.degraded:
            self.suspects_last = conclusive and not second
            self.degraded, self.latched = True, self.latch
            self.detections += 1
        self.last_evidence = t

    def check(self, data: bytes, t_us: int) -> str:
        t = int(t_us)
        if not e2e_ok(self.data_id, data):
            return "WRONG_CRC"
        c = counter_of(data)
        status = "OK"
        if self.last is not None:
            last, t_last = self.last
            d = (c - last) % COUNTER_MODULO
            gap = max(0, t - t_last)
            early = gap < self.min_gap_us(1)
            if d == 0:
                self._evidence(t, early)
                return "REPEATED"
            if early:
                if d <= self.max_delta:
                    self.early = (c, t)
                self._evidence(t)
                return "TOO_EARLY"
            if d > self.max_delta:
                self.last, self.early = (c, t), None
                self._evidence(t)
                return "WRONG_SEQUENCE"
            catching_up = (self.early is not None and (self.early[0] + 1) % COUNTER_MODULO == c
                           and t - self.early[1] >= self.min_gap_us(1))
            if gap < self.min_gap_us(d) and not catching_up:
                self._evidence(t)
                return "COUNTER_AHEAD"
            status = "OK" if d == 1 else "OK_SOME_LOST"
        self.last, self.early = (c, t), None
        if self.degraded:
            if self.last_evidence is not None and t - self.last_evidence < QUIET_US:
                return "LATCHED" if self.latched else status
            self.degraded = self.latched = False
        return status


def stamp_us(t_s: float) -> int:
    """A recorded stamp (s, 6 decimals as candump and the hub write it) in whole us, as the
    rig's receivers take the bus timestamp."""
    return int(round(t_s * 1e6))
