"""`run.mf4` of every run, opened with asammdf as a bench engineer would.

A lock-step and a short real-time `aea run` and an `aea simulate`: asammdf opens each
file with no warning and no error logged; the trace group has one channel per
`trace.csv` column, named as the column, with the same values (`f32` both sides, so
equal), units and comments; the `CAN_DataFrame` bus-logging group holds every frame of
`can.log` (count, ids, DLC, data, stamps), and the DBC attached to it decodes the bus.
`aea simulate` has no bus: its file has the trace group only.
"""

import logging
import subprocess
import warnings

import can
import cantools
import numpy as np
import pytest
from asammdf import MDF

UNTIL = "154"  # 4 s of test phase from the trimmed equilibrium


def aea_run(aea_bin, out, *extra):
    r = subprocess.run(
        [str(aea_bin), "run", "--init", "trim", "--until", UNTIL, "--out", str(out), *extra],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "run.mf4" not in r.stderr, r.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def lockstep_dir(aea_bin, tmp_path_factory):
    return aea_run(aea_bin, tmp_path_factory.mktemp("mf4_lockstep"))


@pytest.fixture(scope="module")
def realtime_dir(aea_bin, tmp_path_factory):
    return aea_run(aea_bin, tmp_path_factory.mktemp("mf4_realtime"), "--mode", "realtime",
                   "--rt-priority", "0", "--cyclictest", "off")


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.records = []

    def emit(self, record):
        self.records.append(record)


def open_clean(path):
    """The file opened with asammdf, its channels and the bus log processed, failing on
    any warning raised or any warning/error asammdf logs."""
    handler = _Collect()
    root = logging.getLogger()
    root.addHandler(handler)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            mdf = MDF(str(path))
            for i, group in enumerate(mdf.groups):
                for ch in group.channels:
                    mdf.get(ch.name, group=i)
    finally:
        root.removeHandler(handler)
    assert not [str(w.message) for w in caught]
    assert not [r.getMessage() for r in handler.records]
    return mdf


def trace_csv(run_dir):
    with open(run_dir / "trace.csv") as f:
        header = f.readline().strip().split(",")
    values = np.loadtxt(run_dir / "trace.csv", delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
    return header, values.astype(np.float32)


UNITS = {"t_s": "s", "total_power_kw": "kW", "gen_voltage_v": "V", "gen_current_a": "A",
         "cabin_temp_c": "degC", "cabin_pressure_mbar": "mbar", "ecs_mass_flow_kg_s": "kg/s",
         "oat_k": "K", "ecs_mode": "", "gen_tripped": ""}


def check_trace(mdf, run_dir):
    header, values = trace_csv(run_dir)
    assert len(values) > 10
    trace = [i for i, g in enumerate(mdf.groups) if g.channel_group.acq_name == "trace"]
    assert len(trace) == 1
    names = [ch.name for ch in mdf.groups[trace[0]].channels]
    assert names == header  # every column, in order, named as the column; t_s the master
    for i, name in enumerate(header):
        sig = mdf.get(name, group=trace[0])
        assert sig.samples.dtype == np.float32, name
        np.testing.assert_array_equal(sig.samples, values[:, i], err_msg=name)
        np.testing.assert_array_equal(sig.timestamps, values[:, 0].astype(np.float64), err_msg=name)
        assert sig.comment, name
        if name in UNITS:
            assert sig.unit == UNITS[name], (name, sig.unit)


def check_can(mdf, run_dir, dbc_path):
    frames = list(can.LogReader(str(run_dir / "can.log")))
    assert len(frames) > 1000
    bus = [i for i, g in enumerate(mdf.groups) if g.channel_group.acq_name == "CAN_DataFrame"]
    assert len(bus) == 1
    g = bus[0]
    assert mdf.groups[g].channel_group.acq_source.bus_type == 2  # CAN
    ids = mdf.get("CAN_DataFrame.ID", group=g).samples.astype(np.uint32)
    ide = mdf.get("CAN_DataFrame.IDE", group=g).samples
    dlc = mdf.get("CAN_DataFrame.DLC", group=g).samples
    data = mdf.get("CAN_DataFrame.DataBytes", group=g)
    assert len(ids) == len(frames)
    assert ids.tolist() == [f.arbitration_id for f in frames]
    assert ide.tolist() == [int(f.is_extended_id) for f in frames]
    assert dlc.tolist() == [f.dlc for f in frames]
    assert [bytes(d[:n]) for d, n in zip(data.samples, dlc)] == [bytes(f.data) for f in frames]
    np.testing.assert_allclose(data.timestamps, [f.timestamp for f in frames], rtol=0, atol=1e-6)
    # The DBC travels with the file: attached, referenced by CAN_DataFrame, and decoding.
    df = mdf.get("CAN_DataFrame", group=g)
    assert df.attachment and df.attachment[1].name == "aea.dbc"
    assert df.attachment[0] == dbc_path.read_bytes()
    assert set(mdf.bus_logging_map["CAN"][1]) == {f.arbitration_id for f in frames}
    db = cantools.database.load_string(df.attachment[0].decode(), database_format="dbc", strict=True)
    for f in frames:
        db.get_message_by_frame_id(f.arbitration_id).decode(f.data)


def test_lockstep_run_mf4(lockstep_dir, dbc_path, tmp_path):
    mdf = open_clean(lockstep_dir / "run.mf4")
    check_trace(mdf, lockstep_dir)
    check_can(mdf, lockstep_dir, dbc_path)
    # asammdf decodes the bus channel with the attached DBC into physical signals
    (tmp_path / "attached.dbc").write_bytes(mdf.get("CAN_DataFrame", group=1).attachment[0])
    decoded = mdf.extract_bus_logging({"CAN": [(str(tmp_path / "attached.dbc"), 0)]})
    db = cantools.database.load_file(str(dbc_path), strict=True)
    epgs = db.get_message_by_name("EPGS_Status")
    want = [epgs.decode(f.data)["GenVoltage"] for f in can.LogReader(str(lockstep_dir / "can.log"))
            if f.arbitration_id == epgs.frame_id]
    got = decoded.get("GenVoltage")
    assert got.unit == "V" and len(want) > 100
    np.testing.assert_allclose(got.samples, want, rtol=0, atol=1e-9)


@pytest.mark.realtime
def test_realtime_run_mf4(realtime_dir, dbc_path):
    mdf = open_clean(realtime_dir / "run.mf4")
    check_trace(mdf, realtime_dir)
    check_can(mdf, realtime_dir, dbc_path)


def test_simulate_mf4_has_the_trace_and_no_bus_group(aea_bin, tmp_path):
    r = subprocess.run([str(aea_bin), "simulate", "--init", "trim", "--until", UNTIL, "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    mdf = open_clean(tmp_path / "run.mf4")
    assert [g.channel_group.acq_name for g in mdf.groups] == ["trace"]
    check_trace(mdf, tmp_path)


def test_an_mf4_that_cannot_be_written_loses_nothing(aea_bin, tmp_path):
    (tmp_path / "run.mf4.part").mkdir()  # the writer's temporary file cannot be created
    r = subprocess.run([str(aea_bin), "simulate", "--init", "trim", "--until", "151", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    errors = [line for line in r.stderr.splitlines() if "run.mf4" in line]
    assert len(errors) == 1 and errors[0].startswith("aea simulate: error: run.mf4: "), r.stderr
    assert not (tmp_path / "run.mf4").exists()
    header, values = trace_csv(tmp_path)
    assert len(values) > 5 and (tmp_path / "summary.json").stat().st_size > 0
