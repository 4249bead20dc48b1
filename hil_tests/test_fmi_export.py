"""The exported FMUs (issue `fmi`, items 1 and 3): `aea fmu export` writes the plant and the
EMS as FMI 3.0 and 2.0 co-simulation FMUs; FMPy validates them, runs the plant alone
against `aea simulate --ems off`, and a Python master couples the two FMUs at 1 ms the way
`aea simulate` couples plant and firmware (per frame: plant outputs -> EMS inputs, EMS
doStep, EMS outputs -> plant inputs, plant doStep), which must give the same trace bit for
bit (f32, as trace.csv holds it) and the same peak and mean power.

The whole mission through the master is a documented command (docs/fmi.md):
`AEA_FMI_UNTIL=600 .venv/bin/python -m pytest -q hil_tests/test_fmi_export.py -k round_trip`.
"""

import csv
import ctypes
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from conftest import REPO  # noqa: E402

SCENARIO = REPO / "scenarios" / "paper.toml"
TEST_START_S = 150.0
# End of the round trip in CI: the first 60 s of the test phase.
UNTIL_S = float(os.environ.get("AEA_FMI_UNTIL", "210"))
FRAME_S = 0.001


@pytest.fixture(scope="module")
def fmus(aea_bin, tmp_path_factory):
    """Every export: {(which, version): path}. `aea fmu export` packs the shared library
    next to `aea` (the Makefile builds it; built here when missing)."""
    if not (aea_bin.parent / "libaea_fmu.so").exists():
        subprocess.run(["cargo", "build", "-q", "-p", "aea-fmu", "--lib"], cwd=REPO, check=True)
    out = tmp_path_factory.mktemp("fmus")
    paths = {}
    for which in ("plant", "ems"):
        for v in (3, 2):
            d = out / f"fmi{v}"
            r = subprocess.run(
                [str(aea_bin), "fmu", "export", which, "--fmi", str(v), "--scenario", str(SCENARIO), "--out", str(d)],
                capture_output=True, text=True, cwd=REPO, timeout=60,
            )
            assert r.returncode == 0, r.stderr
            paths[(which, v)] = pathlib.Path(r.stdout.strip())
    return paths


def read_trace(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    data = np.array(rows[1:], dtype=np.float32)
    return cols, data


@pytest.fixture(scope="module")
def simulated(aea_bin, tmp_path_factory):
    """`aea simulate` with the EMS up to UNTIL_S: (trace columns, rows, summary)."""
    (cols, ref), summary = run_simulate(aea_bin, tmp_path_factory.mktemp("sim"), "on", UNTIL_S)
    return cols, ref, summary


@pytest.fixture(scope="module")
def simulated_off(aea_bin, tmp_path_factory):
    """`aea simulate --ems off` up to just after the test start: (columns, rows)."""
    (cols, ref), _ = run_simulate(aea_bin, tmp_path_factory.mktemp("off"), "off", TEST_START_S + 1)
    return cols, ref


def run_simulate(aea_bin, out, ems, until):
    r = subprocess.run(
        [str(aea_bin), "simulate", str(SCENARIO), "--ems", ems, "--until", str(until), "--out", str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    return read_trace(out / "trace.csv"), json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("which", ["plant", "ems"])
@pytest.mark.parametrize("version", [3, 2])
def test_validate_fmu_finds_no_problem(fmus, which, version):
    path = fmus[(which, version)]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == ("3.0" if version == 3 else "2.0")
    cs = md.coSimulation
    assert cs.modelIdentifier == f"aea_{which}"
    assert cs.canHandleVariableCommunicationStepSize
    if version == 3:
        assert float(cs.fixedInternalStepSize) == 0.001
    import zipfile

    names = zipfile.ZipFile(path).namelist()
    plat = "x86_64-linux" if version == 3 else "linux64"
    assert f"binaries/{plat}/aea_{which}.so" in names
    assert {"resources/scenario.toml", "resources/mission.csv"} <= set(names)


def test_export_bad_input_is_one_line_and_exit_2(aea_bin, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nmission = "nope.csv"\n')
    r = subprocess.run(
        [str(aea_bin), "fmu", "export", "plant", "--scenario", str(bad), "--out", str(tmp_path)],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0], r.stderr


@pytest.mark.parametrize("version", [3, 2])
def test_plant_alone_matches_simulate_ems_off(simulated_off, fmus, version):
    """`fmpy.simulate_fmu` of the plant over the first 25 s (the enabling sequence up to
    the flight controls and landing gear) gives the trace of `aea simulate --ems off` bit
    for bit (f32)."""
    cols, ref = simulated_off
    window_s = 25.0
    md = read_model_description(str(fmus[("plant", version)]))
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    shared = [c for c in cols if c in outputs]
    assert len(shared) >= 60, shared
    res = fmpy.simulate_fmu(
        str(fmus[("plant", version)]), stop_time=window_s, step_size=FRAME_S, output_interval=FRAME_S,
        output=shared, fmi_type="CoSimulation",
    )
    t_ms = np.rint(res["time"] * 1000).astype(np.int64)
    ref_ms = np.rint(ref[:, 0].astype(np.float64) * 1000).astype(np.int64)
    idx = {t: k for k, t in enumerate(t_ms)}
    rows = [(k, idx[t]) for k, t in enumerate(ref_ms) if t in idx and 0 < t <= window_s * 1000]
    assert len(rows) >= 249
    for c in shared:
        a = ref[[r[0] for r in rows], cols.index(c)]
        b = np.asarray(res[c], dtype=np.float64)[[r[1] for r in rows]].astype(np.float32)
        assert np.array_equal(a, b), f"{c}: first difference at t = {ref[rows[np.argmax(a != b)][0], 0]} s"


class Slave:
    """One FMU through FMPy's low-level API, with the value-reference arrays of its
    exchange prepared once (per frame only C calls on preallocated buffers)."""

    def __init__(self, path, version, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.v = version
        cls = FMU3Slave if version == 3 else FMU2Slave
        self.fmu = cls(
            guid=self.md.guid, unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name,
        )
        self.fmu.instantiate()
        if version == 2:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode(**({"startTime": 0.0} if version == 3 else {}))
        self.fmu.exitInitializationMode()
        self.vars = {v.name: v for v in self.md.modelVariables}
        # The ctypes functions FMPy bound (argument types set by FMPy), called directly:
        # FMPy's Python wrappers cost more than the models per 1 ms frame.
        f = self.fmu.dll
        self._step3 = getattr(f, "fmi3DoStep", None)
        self._step2 = getattr(f, "fmi2DoStep", None)
        if version == 3:
            self.get = {"Float64": f.fmi3GetFloat64, "Int32": f.fmi3GetInt32, "Boolean": f.fmi3GetBoolean}
            self.set = {"Float64": f.fmi3SetFloat64, "Int32": f.fmi3SetInt32, "Boolean": f.fmi3SetBoolean}
            self.ctype = {"Float64": ctypes.c_double, "Int32": ctypes.c_int32, "Boolean": ctypes.c_bool}
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last = ctypes.c_double()
        else:
            self.get = {"Real": f.fmi2GetReal, "Integer": f.fmi2GetInteger, "Boolean": f.fmi2GetBoolean}
            self.set = {"Real": f.fmi2SetReal, "Integer": f.fmi2SetInteger, "Boolean": f.fmi2SetBoolean}
            self.ctype = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}

    def do_step(self, t, h):
        c = self.fmu.component
        if self.v == 3:
            a, b, e = (ctypes.byref(x) for x in self._flags)
            s = self._step3(c, t, h, True, a, b, e, ctypes.byref(self._last))
        else:
            s = self._step2(c, t, h, 1)
        assert s == 0, f"doStep(t = {t}) returned {s}"

    def terminate(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


class Link:
    """Variables of one type copied from `src`'s outputs to `dst`'s inputs of the same name."""

    def __init__(self, src, dst, names, ty):
        self.src, self.dst, self.ty = src, dst, ty
        n = len(names)
        vr_t = ctypes.c_uint32 * n
        self.n = n
        self.vr_src = vr_t(*[src.vars[x].valueReference for x in names])
        self.vr_dst = vr_t(*[dst.vars[x].valueReference for x in names])
        self.buf = (src.ctype[ty] * n)()
        self.names = names
        self._get = src.get[ty]
        self._set = dst.set[ty]
        self._sc, self._dc = src.fmu.component, dst.fmu.component
        self._v3 = src.v == 3

    def copy(self):
        if self._v3:
            s = self._get(self._sc, self.vr_src, self.n, self.buf, self.n)
            s |= self._set(self._dc, self.vr_dst, self.n, self.buf, self.n)
        else:
            s = self._get(self._sc, self.vr_src, self.n, self.buf)
            s |= self._set(self._dc, self.vr_dst, self.n, self.buf)
        assert s == 0, f"exchange of {self.names} returned {s}"


def links(src, dst):
    """One link per type for every output of `src` that is an input of `dst`."""
    by_type = {}
    for v in src.md.modelVariables:
        w = dst.vars.get(v.name)
        if v.causality == "output" and w is not None and w.causality == "input":
            assert w.type == v.type, v.name
            by_type.setdefault(v.type, []).append(v.name)
    return [Link(src, dst, names, ty) for ty, names in by_type.items()]


def co_simulate(plant_path, ems_path, version, until_s, trace_cols, trace_every):
    """The master: `aea simulate`'s order per 1 ms frame. Returns the trace rows (f32) at
    every `trace_every` frames, and the peak and mean total power of the test phase."""
    plant = Slave(plant_path, version, "plant")
    ems = Slave(ems_path, version, "ems")
    p2e, e2p = links(plant, ems), links(ems, plant)
    # Where each trace column is found: (link, index) of a buffer the exchange fills
    # (plant outputs through p2e, commands through e2p), or a plant-only output.
    where = {}
    for lk in p2e + e2p:
        for k, n in enumerate(lk.names):
            where[n] = (lk, k)
    extra = [c for c in trace_cols if c not in where and c in plant.vars]
    ex_link = None
    if extra:
        ty = plant.vars[extra[0]].type
        assert all(plant.vars[c].type == ty for c in extra), extra
        ex_link = Link(plant, plant, extra, ty)
        for k, n in enumerate(extra):
            where[n] = (ex_link, k)
    missing = [c for c in trace_cols if c not in where]
    assert not missing, missing
    power = where["total_power_kw"]
    rows = []
    n_frames = int(round(until_s / FRAME_S))
    first_test = int(round(TEST_START_S / FRAME_S))
    peak, total, count = -np.inf, 0.0, 0
    for f in range(n_frames):
        t = f * FRAME_S
        for lk in p2e:
            lk.copy()
        ems.do_step(t, FRAME_S)
        for lk in e2p:
            lk.copy()
        if f >= first_test:
            p = power[0].buf[power[1]]
            total += p
            count += 1
            if p > peak:
                peak = p
        if f % trace_every == 0:
            if ex_link is not None:
                ex_link._get(ex_link._sc, ex_link.vr_src, ex_link.n, ex_link.buf, *([ex_link.n] if version == 3 else []))
            rows.append([float(where[c][0].buf[where[c][1]]) for c in trace_cols])
        plant.do_step(t, FRAME_S)
    plant.terminate()
    ems.terminate()
    return np.array(rows, dtype=np.float64).astype(np.float32), peak, (total / count if count else float("nan"))


def test_round_trip_reproduces_simulate(simulated, fmus):
    """FMI 3.0: plant FMU + EMS FMU at 1 ms, over the enabling sequence and the first 60 s
    of the test phase (the EMS sheds from 187 s on), reproduce `aea simulate` bit for bit:
    every trace column (f32) and the summary's peak and mean power (f64)."""
    cols, ref, summary = simulated
    # The trace's `t_s` is the plant's `t_s` output; every other column is a plant output
    # or an EMS command of the same name.
    rows, peak, mean = co_simulate(
        fmus[("plant", 3)], fmus[("ems", 3)], 3, UNTIL_S, cols, trace_every=100,
    )
    assert rows.shape == ref.shape, (rows.shape, ref.shape)
    for k, c in enumerate(cols):
        diff = rows[:, k] != ref[:, k]
        assert not diff.any(), f"{c}: first difference at t = {ref[np.argmax(diff), 0]} s"
    assert peak == summary["peak_power_kw"], (peak, summary["peak_power_kw"])
    assert mean == summary["mean_power_kw"], (mean, summary["mean_power_kw"])
    # The EMS acted in the window (the comparison is not of two idle runs).
    assert summary["peak_power_kw"] < summary["peak_power_no_ems_kw"]


def test_round_trip_fmi2_reproduces_simulate_prefix(simulated, fmus):
    """FMI 2.0: the same master over the first 20 s (CI time; the models and the exchange
    are those of FMI 3.0, only the C interface differs) gives `aea simulate`'s trace bit
    for bit over the same rows."""
    cols, ref, _ = simulated
    until = 20.0
    rows, _, _ = co_simulate(fmus[("plant", 2)], fmus[("ems", 2)], 2, until, cols, trace_every=100)
    n = len(rows)
    assert n == int(round(until / 0.1))
    for k, c in enumerate(cols):
        diff = rows[:, k] != ref[:n, k]
        assert not diff.any(), f"{c}: first difference at t = {ref[np.argmax(diff), 0]} s"


@pytest.mark.parametrize("version", [3, 2])
def test_an_fmu_error_is_a_status_and_a_logged_line(fmus, version, capfd):
    """Through FMPy's own loggers (FMI 2.0's is variadic C): setting an output is an error
    status and one logged line naming the variable; a step off the 1 ms grid as well."""
    from fmpy.fmi1 import FMICallException

    s = Slave(fmus[("plant", version)], version, "bad")
    out = s.vars["total_power_kw"].valueReference
    with pytest.raises(FMICallException):
        if version == 3:
            s.fmu.setFloat64([out], [1.0])
        else:
            s.fmu.setReal([out], [1.0])
    assert "total_power_kw" in capfd.readouterr().out
    s.fmu.reset()
    if version == 2:
        s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.0, 0.0015)
    assert "whole number of 1 ms frames" in capfd.readouterr().out
    s.fmu.freeInstance()


@pytest.fixture(scope="module")
def simulated_dir(aea_bin, tmp_path_factory):
    """The run directory of `aea simulate` with the EMS up to UNTIL_S (built-in plant)."""
    out = tmp_path_factory.mktemp("sim_builtin")
    run_simulate(aea_bin, out, "on", UNTIL_S)
    return out


@pytest.mark.parametrize("version", [3, 2])
def test_simulate_with_the_exported_plant_imported_reproduces_the_built_in_run(
        aea_bin, fmus, simulated_dir, tmp_path, version):
    """`aea simulate --plant-fmu`: the exported plant FMU in place of the built-in models,
    the EMS in the loop as always: trace.csv (EMS run) and trace_no_ems.csv (baseline) are
    the built-in run's byte for byte, and every deterministic summary figure is equal.
    FMI 3.0 over the whole make-test window, FMI 2.0 over its first 20 s of test."""
    until = UNTIL_S if version == 3 else TEST_START_S + 20
    ref = simulated_dir
    if version == 2:
        ref = tmp_path / "ref"
        run_simulate(aea_bin, ref, "on", until)
    out = tmp_path / "imported"
    r = subprocess.run(
        [str(aea_bin), "simulate", str(SCENARIO), "--until", str(until), "--plant-fmu",
         str(fmus[("plant", version)]), "--out", str(out)],
        capture_output=True, text=True, cwd=REPO, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    for f in ("trace.csv", "trace_no_ems.csv"):
        assert (out / f).read_bytes() == (ref / f).read_bytes(), f
    a, b = (json.loads((d / "summary.json").read_text()) for d in (ref, out))
    clock = {"wall_s", "cpu_s", "realtime_factor", "realtime_factor_cpu"}
    assert {k: v for k, v in a.items() if k not in clock} == {k: v for k, v in b.items() if k not in clock}
    assert b["test_frames"] == round((until - TEST_START_S) / FRAME_S)  # not an empty run


def test_a_plant_fmu_without_the_plants_variables_is_refused(aea_bin, fmus, tmp_path):
    """The EMS FMU is no plant: exit 2, one line naming the file and the first missing
    variable, before anything runs; and the plant FMU starts at t = 0 (no --init trim)."""
    ems = fmus[("ems", 3)]
    r = subprocess.run([str(aea_bin), "simulate", str(SCENARIO), "--plant-fmu", str(ems),
                        "--out", str(tmp_path / "x")], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(ems) in lines[0] and "variable `" in lines[0], lines
    r = subprocess.run([str(aea_bin), "simulate", str(SCENARIO), "--init", "trim", "--plant-fmu",
                        str(fmus[("plant", 3)]), "--out", str(tmp_path / "y")],
                       capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 2 and "--init settle" in r.stderr, r.stderr
