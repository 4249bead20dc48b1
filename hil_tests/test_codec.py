"""Cross-check of the Rust codec (dbc-codegen + can_dbc) against cantools, both ways,
and of the E2E CRCs against the suite's own CRC (hil_tests/e2e.py, written apart from the Rust)."""

import json
import random
import subprocess

import cantools
import pytest
from e2e import crc8_p11  # the suite's one Profile 11 CRC, written apart from the Rust


def test_crc_check_value():
    # Catalogue check value of these parameters (CRC-8/GSM-A) over "123456789".
    assert crc8_p11(b"123456789") == 0x37


@pytest.fixture(scope="module")
def db(dbc_path):
    return cantools.database.load_file(str(dbc_path), strict=True)


@pytest.fixture(scope="module")
def rust_vectors(vectors_bin):
    out = subprocess.run([str(vectors_bin), "encode"], check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines()]


def test_dbc_loads_strictly_and_every_message_has_a_period(db):
    assert len(db.messages) >= 20
    for m in db.messages:
        assert m.length <= 8, m.name
        assert not m.is_extended_frame, m.name
        if m.send_type == "Event":
            assert m.cycle_time in (None, 0), m.name
        else:
            assert m.cycle_time and m.cycle_time > 0, f"{m.name} has no GenMsgCycleTime"
        assert m.senders, f"{m.name} has no sender"
        for s in m.signals:
            assert s.receivers, f"{m.name}.{s.name} has no receiver"


def test_rust_vectors_cover_every_message(db, rust_vectors):
    names = {v["name"] for v in rust_vectors}
    assert names == {m.name for m in db.messages}
    kinds = {v["kind"] for v in rust_vectors}
    assert kinds == {"min", "max", "zero", "random"}


def test_cantools_decodes_what_rust_encodes(db, rust_vectors):
    checked = 0
    for v in rust_vectors:
        msg = db.get_message_by_frame_id(v["id"])
        data = bytes.fromhex(v["data"])
        assert len(data) == msg.length
        decoded = msg.decode(data, decode_choices=False, scaling=True)
        for sig in msg.signals:
            want = v["signals"][sig.name]
            got = decoded[sig.name]
            assert got == pytest.approx(want, abs=sig.scale * 1e-6), f"{msg.name}.{sig.name} ({v['kind']})"
            checked += 1
    assert checked > 1000


def test_e2e_crc_matches_independent_crc(db, rust_vectors):
    protected = [v for v in rust_vectors if "e2e" in v]
    assert len(protected) >= 20 * 10
    for v in protected:
        e2e = v["e2e"]
        data = bytes.fromhex(e2e["data"])
        data_id = e2e["data_id"]
        msg = db.get_message_by_frame_id(v["id"])
        assert msg.dbc.attributes["E2EDataId"].value == data_id
        assert data[1] & 0x0F == e2e["counter"]
        assert data[1] >> 4 == (data_id >> 8) & 0x0F
        assert data[0] == crc8_p11(bytes([data_id & 0xFF, 0x00]) + data[1:]), msg.name
        # cantools sees the same header through the DBC's signals.
        d = msg.decode(data, decode_choices=False)
        assert d["E2E_Crc"] == data[0] and d["E2E_Counter"] == e2e["counter"]


def test_rust_decodes_what_cantools_encodes(db, vectors_bin):
    rng = random.Random(20261213)
    lines = []
    expected = []
    for msg in db.messages:
        for _ in range(25):
            values = {}
            for sig in msg.signals:
                lo = sig.minimum if sig.minimum is not None else 0
                hi = sig.maximum if sig.maximum is not None else 0
                raw_lo = int(-(-(lo - sig.offset) // sig.scale))
                raw_hi = int((hi - sig.offset) // sig.scale)
                raw = rng.randint(raw_lo, raw_hi)
                values[sig.name] = raw * sig.scale + sig.offset
            data = msg.encode(values, scaling=True, strict=True)
            raw_values = msg.decode(data, decode_choices=False, scaling=False)
            lines.append(json.dumps({"id": msg.frame_id, "data": data.hex()}))
            expected.append((msg, values, raw_values))
    out = subprocess.run(
        [str(vectors_bin), "decode"], input="\n".join(lines) + "\n", check=True, capture_output=True, text=True
    ).stdout.splitlines()
    assert len(out) == len(expected)
    for line, (msg, values, raw_values) in zip(out, expected):
        got = json.loads(line)
        for sig in msg.signals:
            assert got["raw"][sig.name] == raw_values[sig.name], f"{msg.name}.{sig.name} raw"
            assert got["signals"][sig.name] == pytest.approx(values[sig.name], abs=sig.scale * 1e-6), (
                f"{msg.name}.{sig.name}"
            )


def test_python_guard_mirrors_the_rust_guard(vectors_bin):
    """hil_tests/e2e.py's GuardedReceiver gives the Rust guard's verdict on every frame of
    the streams `vectors guard` writes (real sender with jitter and losses beside floods of
    forged, frozen, replayed and counter-continuing frames, and noise)."""
    from e2e import GuardedReceiver
    out = subprocess.run([str(vectors_bin), "guard"], check=True, capture_output=True, text=True).stdout
    streams = [json.loads(line) for line in out.splitlines()]
    assert len(streams) == 200
    seen = set()
    for s in streams:
        rx = GuardedReceiver(s["data_id"], s["cycle_us"], s["latch"])
        for i, (t, data, verdict, degraded, suspects) in enumerate(s["frames"]):
            got = rx.check(bytes.fromhex(data), t)
            assert (got, rx.degraded, rx.suspects_last) == (verdict, degraded, suspects), (s["cycle_us"], i, t, data)
            seen.add(verdict)
    # every verdict occurs, so each rule is compared
    assert seen == {"OK", "OK_SOME_LOST", "REPEATED", "WRONG_SEQUENCE", "WRONG_CRC", "TOO_EARLY",
                    "COUNTER_AHEAD", "LATCHED"}
