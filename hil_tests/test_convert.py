"""CAN logs for Vector tools: `aea convert can.log --to blf|asc` and `aea run
--can-log-format`, read back with python-can's own readers (`can.LogReader`) and every
frame decoded by cantools with `can_dbc/aea.dbc`; counts and contents equal to can.log.
Bad input (a missing file, a malformed line) is one line on stderr and exit status 2.
"""

import datetime
import subprocess

import can
import cantools
import pytest

UNTIL = "153"


@pytest.fixture(scope="module")
def run_dir(aea_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("convert_run")
    r = subprocess.run(
        [str(aea_bin), "run", "--init", "trim", "--until", UNTIL, "--out", str(out), "--can-log-format", "asc"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def convert(aea_bin, src, to, out):
    return subprocess.run([str(aea_bin), "convert", str(src), "--to", to, "--out", str(out)],
                          capture_output=True, text=True, timeout=60)


def read(path, **kw):
    return list(can.LogReader(str(path), **kw))


def same_frames(got, want, atol_s=1e-6, relative=False):
    assert len(got) == len(want) > 0
    t0g, t0w = (got[0].timestamp, want[0].timestamp) if relative else (0.0, 0.0)
    for g, w in zip(got, want):
        assert (g.arbitration_id, g.is_extended_id, g.dlc, bytes(g.data)) == \
               (w.arbitration_id, w.is_extended_id, w.dlc, bytes(w.data)), (g, w)
        assert not g.is_remote_frame and not g.is_error_frame
        assert abs((g.timestamp - t0g) - (w.timestamp - t0w)) <= atol_s, (g, w)


def decode_all(frames, dbc_path):
    db = cantools.database.load_file(str(dbc_path), strict=True)
    for f in frames:
        db.get_message_by_frame_id(f.arbitration_id).decode(bytes(f.data))


@pytest.mark.parametrize("to", ["blf", "asc"])
def test_run_can_log_round_trips(aea_bin, run_dir, dbc_path, tmp_path, to):
    want = read(run_dir / "can.log")
    out = tmp_path / f"can.{to}"
    r = convert(aea_bin, run_dir / "can.log", to, out)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"aea convert: {len(want)} frames -> {out}"
    got = read(out)
    # Lock-step stamps count simulation time: both formats carry them from 0 exactly.
    same_frames(got, want)
    decode_all(got, dbc_path)


def test_recording_writes_the_chosen_format_beside_can_log(aea_bin, run_dir, tmp_path):
    assert (run_dir / "can.log").stat().st_size > 0
    out = tmp_path / "can.asc"
    assert convert(aea_bin, run_dir / "can.log", "asc", out).returncode == 0
    assert (run_dir / "can.asc").read_bytes() == out.read_bytes()
    same_frames(read(run_dir / "can.asc"), read(run_dir / "can.log"))


@pytest.mark.realtime
def test_realtime_recording_writes_blf_with_wall_clock_stamps(aea_bin, dbc_path, tmp_path):
    r = subprocess.run(
        [str(aea_bin), "run", "--mode", "realtime", "--rt-priority", "0", "--cyclictest", "off", "--init", "trim",
         "--until", "152", "--out", str(tmp_path), "--can-log-format", "blf"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    want = read(tmp_path / "can.log")
    assert want[0].timestamp > 1e9  # Unix time
    got = read(tmp_path / "can.blf")
    same_frames(got, want)
    decode_all(got, dbc_path)


WALL = """(1797453767.123456) can0 020#0102030405060708
(1797453767.124001) can0 1ABCDEF0#
(1797453768.000999) can0 7FF#FF
(1797453769.500000) can0 00000001#00112233
"""


@pytest.mark.parametrize("to", ["blf", "asc"])
def test_wall_clock_stamps_and_extended_ids(aea_bin, tmp_path, to):
    src = tmp_path / "wall.log"
    src.write_text(WALL)
    out = tmp_path / f"wall.{to}"
    assert convert(aea_bin, src, to, out).returncode == 0
    want = read(src)
    if to == "blf":
        same_frames(read(out), want)  # absolute: BLF's header start is UTC
    else:
        # ASC's stamps count from the header's date (written in UTC, to the millisecond);
        # python-can reads that date as local time: undo the zone's offset.
        same_frames(read(out), want, relative=True)
        offset_s = datetime.datetime.fromtimestamp(want[0].timestamp).astimezone().utcoffset().total_seconds()
        absolute = read(out, relative_timestamp=False)
        assert abs(absolute[0].timestamp + offset_s - want[0].timestamp) < 1e-6


@pytest.mark.parametrize("content, where", [
    (None, "missing.log: cannot read"),
    ("(1.000000) can0 020#01\n(1.001000) can0 020#0\n", "bad.log:2: data: expected"),
    ("(1.000000) can0 020#01\nnot a candump line\n", "bad.log:2: line: expected"),
    ("(1.0) can0 020#01\n", "bad.log:1: timestamp: expected"),
])
def test_bad_input_is_one_line_and_status_2(aea_bin, tmp_path, content, where):
    src = tmp_path / ("missing.log" if content is None else "bad.log")
    if content is not None:
        src.write_text(content)
    r = convert(aea_bin, src, "blf", tmp_path / "out.blf")
    assert r.returncode == 2, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aea: error: ") and where in lines[0], r.stderr
    assert not (tmp_path / "out.blf").exists()
