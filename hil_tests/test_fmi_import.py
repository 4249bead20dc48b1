"""FMU import (`[[fmu]]` scenario blocks): the test FMU of hil_tests/fmus/ (FMI 2.0 and
3.0, built here with gcc) as an extra load and as a partner ECS, in `aea simulate`,
`aea run` lock-step and a short real-time run, and every bad FMU of issue 14 (exit
status and message). Runs start at equilibrium (`--init trim`, test start 150 s) and
are a few seconds long."""

import csv
import json
import shutil
import subprocess

import pytest

from conftest import REPO
from fmu_build import build_fmu

TEST_START_S = 150.0
# Test FMU defaults: p_nominal_w at v_nominal_v = 270 V, resistive below.
EXTRA_W = 700.0


def block(fmu: str, *, channel="ife", replaces="none", step_s="0.01", inputs=None, outputs=None, params=None) -> str:
    inputs = inputs if inputs is not None else {"v_supply": "channel_voltage_v"}
    outputs = outputs if outputs is not None else {"p_elec": "channel_power_w"}
    params = params if params is not None else {"p_nominal_w": EXTRA_W}
    lines = [
        "",
        "[[fmu]]",
        f'path = "{fmu}"',
        f'replaces = "{replaces}"',
        f'channel = "{channel}"',
        f"step_s = {step_s}",
        "[fmu.inputs]",
        *(f'{k} = "{v}"' for k, v in inputs.items()),
        "[fmu.outputs]",
        *(f'{k} = "{v}"' for k, v in outputs.items()),
        "[fmu.parameters]",
        *(f"{k} = {v}" for k, v in params.items()),
    ]
    return "\n".join(lines) + "\n"


def scenario(dir_, name, blocks: str):
    """The paper scenario with `blocks` appended, in `dir_` beside its mission."""
    shutil.copy(REPO / "scenarios" / "paper_mission.csv", dir_ / "paper_mission.csv")
    text = (REPO / "scenarios" / "paper.toml").read_text().replace('name = "paper"', f'name = "{name}"')
    p = dir_ / f"{name}.toml"
    p.write_text(text + blocks)
    return p


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmus")
    return {v: build_fmu(d, v) for v in (2, 3)}, d


def simulate(aea_bin, scen, out, *extra, until=152.0):
    return subprocess.run(
        [str(aea_bin), "simulate", str(scen), "--init", "trim", "--until", str(until), "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=120,
    )


def rows(out):
    with open(out / "trace.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def baseline(aea_bin, tmp_path_factory):
    d = tmp_path_factory.mktemp("base")
    scen = scenario(d, "base", "")
    r = simulate(aea_bin, scen, d / "out", "--ems", "off")
    assert r.returncode == 0, r.stderr[-2000:]
    return rows(d / "out")


@pytest.mark.parametrize("fmi", [2, 3])
def test_an_extra_load_shows_on_its_channel(aea_bin, fmus, baseline, tmp_path, fmi):
    fm, d = fmus
    scen = scenario(d, f"extra{fmi}", block(fm[fmi].name))
    r = simulate(aea_bin, scen, tmp_path, "--ems", "off")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "FMU doStep: 200 calls" in r.stderr, r.stderr  # 2 s at 10 ms
    got = rows(tmp_path)
    assert len(got) == len(baseline)
    # from the start (initialised with the plant's signals), the IFE channel carries the
    # FMU's 0.7 kW more
    for a, b in zip(got, baseline):
        extra = float(a["ife_power_kw"]) - float(b["ife_power_kw"])
        assert abs(extra - EXTRA_W / 1e3) < 0.01, (a["t_s"], extra)
        # the total goes up by the same power (within the bus's droop)
        assert abs(float(a["total_power_kw"]) - float(b["total_power_kw"]) - extra) < 0.02


def test_the_sspc_switching_its_channel_off_removes_it(aea_bin, fmus, tmp_path):
    """With the EMS on, the paper case crosses its threshold near 180 s and the EMS
    fades IFE (channel C) down to off: the FMU's power goes with the built-in load's."""
    fm, d = fmus
    scen = scenario(d, "shed", block(fm[3].name))
    r = simulate(aea_bin, scen, tmp_path, "--ems", "on", until=190.0)
    assert r.returncode == 0, r.stderr[-2000:]
    got = rows(tmp_path)
    on = [x for x in got if float(x["ife_voltage_v"]) > 265.0]
    off = [x for x in got if float(x["ife_voltage_v"]) == 0.0]
    assert on and off, "IFE was not switched off by the EMS in 150..190 s"
    assert all(float(x["ife_power_kw"]) > 1.6 for x in on[1:])  # 1 kW built-in + 0.7 kW
    assert all(float(x["ife_power_kw"]) == 0.0 for x in off)


def test_the_sspc_protects_its_channel_from_the_fmu(aea_bin, fmus, tmp_path):
    """40 kW more on the IPS parting strips' channel (rated 125 % of its budget) trips
    its SSPC (I2t): the channel's voltage, and with it the FMU's power, go to zero."""
    fm, d = fmus
    scen = scenario(d, "trip", block(fm[3].name, channel="ips_parting", params={"p_nominal_w": 40000.0}))
    r = simulate(aea_bin, scen, tmp_path, "--ems", "off", until=160.0)
    assert r.returncode == 0, r.stderr[-2000:]
    got = rows(tmp_path)
    tripped = [x for x in got if float(x["ips_parting_voltage_v"]) == 0.0 and float(x["ips_parting_supply_cmd"]) > 0]
    assert tripped, "the parting strips' SSPC did not trip"
    first = got.index(tripped[0])
    before = float(got[first - 1]["ips_power_kw"])
    assert before - float(tripped[0]["ips_power_kw"]) > 30.0, (before, tripped[0]["ips_power_kw"])


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_partner_ecs_replaces_the_built_in_one(aea_bin, fmus, tmp_path, fmi):
    """`replaces = "ecs"`: the ECS channel carries the FMU's power alone (the built-in
    75 kW ECS is not stepped), which follows the EMS's mode command it reads."""
    fm, d = fmus
    ecs = block(
        fm[fmi].name,
        channel="ecs",
        replaces="ecs",
        step_s="0.02",
        inputs={"v_supply": "channel_voltage_v", "mode": "ecs_mode_cmd"},
        params={"p_nominal_w": 40000.0, "tau_s": 0.5},
    )
    scen = scenario(d, f"ecs{fmi}", ecs)
    r = simulate(aea_bin, scen, tmp_path, "--ems", "on", until=160.0)
    assert r.returncode == 0, r.stderr[-2000:]
    got = rows(tmp_path)
    # initialised with the plant's signals at the start (inputs set in initialisation
    # mode): no start-up transient, the lag has nothing to settle
    for x in got:
        mode = float(x["ecs_mode_cmd"])
        want = 40.0 * (1 - 0.15 * mode) * (float(x["ecs_voltage_v"]) / 270.0) ** 2
        assert abs(float(x["ecs_power_kw"]) - want) < 0.05 * want, (x["t_s"], x["ecs_power_kw"], want)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["critical_loads_shed"] == 0
    assert s["peak_power_kw"] < s["peak_power_no_ems_kw"] + 1e-9


def rig(aea_bin, scen, out, *extra, until=152.0, timeout=180):
    return subprocess.run(
        [str(aea_bin), "run", str(scen), "--init", "trim", "--until", str(until), "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_lockstep_run_equals_simulate(aea_bin, fmus, tmp_path):
    fm, d = fmus
    scen = scenario(d, "ls", block(fm[2].name))
    r = rig(aea_bin, scen, tmp_path / "run")
    assert r.returncode == 0, r.stderr[-3000:]
    r = simulate(aea_bin, scen, tmp_path / "sim")
    assert r.returncode == 0, r.stderr[-2000:]
    a, b = rows(tmp_path / "run"), rows(tmp_path / "sim")
    assert len(a) == len(b)
    assert [x["ife_power_kw"] for x in a] == [x["ife_power_kw"] for x in b]
    assert float(a[-1]["ife_power_kw"]) > 1.6  # built-in 1 kW + the FMU's 0.7 kW


@pytest.mark.realtime
def test_a_short_realtime_run_times_do_step_as_its_own_phase(aea_bin, fmus, tmp_path):
    fm, d = fmus
    scen = scenario(d, "rt", block(fm[3].name))
    r = rig(aea_bin, scen, tmp_path, "--mode", "realtime", "--rt-priority", "0", "--cyclictest", "off")
    assert r.returncode == 0, r.stderr[-3000:]
    got = rows(tmp_path)
    assert float(got[-1]["ife_power_kw"]) > 1.6
    plant = json.loads((tmp_path / "plant.json").read_text())
    phases = plant["timing"]["phases_us"]
    # 2 s at 10 ms: one doStep every 10 frames
    assert 190 <= phases["fmu_do_step"]["count"] <= 201, phases["fmu_do_step"]
    assert phases["models"]["count"] >= 1900


# ---- bad FMUs: one line naming the file and the variable, exit 2 before the run ----


def bad_cases(d, fm):
    """(name, scenario blocks, text the error line must hold)."""
    nocs = build_fmu(d, 3, name="no_cosim", cosim=False)
    win = build_fmu(d, 2, name="win_only", platform_dir="win64")
    f2 = fm[2].name
    return [
        ("missing", block("nowhere.fmu"), ["nowhere.fmu", "cannot read the FMU"]),
        ("platform", block(win.name), ["win_only.fmu", "binaries/linux64/aea_test_load.so"]),
        ("no_cosim", block(nocs.name), ["no_cosim.fmu", "expected a co-simulation FMU"]),
        (
            "unknown",
            block(f2, inputs={"v_nowhere": "channel_voltage_v"}),
            [f2, "variable `v_nowhere`", "not in modelDescription.xml"],
        ),
        (
            "causality",
            block(f2, inputs={"p_elec": "channel_voltage_v"}),
            [f2, "variable `p_elec`", "expected causality input, found output"],
        ),
        (
            "type",
            block(f2, outputs={"p_elec": "channel_power_w", "steps": "ecs_outlet_temp_c"}, channel="ecs", replaces="ecs"),
            [f2, "variable `steps`", "expected type Real, found Integer"],
        ),
        ("param_type", block(f2, params={"p_nominal_w": "true"}), [f2, "variable `p_nominal_w`", "expected type"]),
        ("step", block(f2, step_s="0.0015"), ["fmu[0].step_s", "a multiple of the 1 ms frame"]),
    ]


@pytest.mark.parametrize("cmd", ["simulate", "run"])
def test_every_bad_fmu_is_one_line_and_exit_2(aea_bin, fmus, tmp_path, cmd):
    fm, d = fmus
    for name, blocks, needles in bad_cases(d, fm):
        scen = scenario(d, f"bad_{name}", blocks)
        r = (simulate if cmd == "simulate" else rig)(aea_bin, scen, tmp_path / name)
        assert r.returncode == 2, (name, r.returncode, r.stderr[-2000:])
        err = [line for line in r.stderr.splitlines() if line.strip()]
        assert len(err) == 1, (name, err)
        for n in needles:
            assert n in err[0], (name, n, err[0])
        assert not (tmp_path / name / "rig.json").exists(), name  # nothing started


@pytest.mark.parametrize("cmd", ["simulate", "run"])
def test_an_fmu_error_during_a_step_is_exit_1_with_the_trace_so_far(aea_bin, fmus, tmp_path, cmd):
    fm, d = fmus
    scen = scenario(d, f"fail_{cmd}", block(fm[3].name, params={"p_nominal_w": EXTRA_W, "fail_at_s": 151.0}))
    run = simulate if cmd == "simulate" else rig
    r = run(aea_bin, scen, tmp_path, until=153.0)
    assert r.returncode == 1, r.stderr[-2000:]
    err = [line for line in r.stderr.splitlines() if line.startswith("aea: error")]
    assert len(err) == 1, r.stderr
    assert "test_load_fmi3.fmu" in err[0] and "doStep" in err[0] and "fail_at_s reached" in err[0], err[0]
    got = rows(tmp_path)
    last_t = float(got[-1]["t_s"])
    assert TEST_START_S < last_t <= 151.0 + 1e-6, last_t


# ---- an FMU none of us wrote the binary of: pythonfmu's (FMI 2.0, embeds Python) ----


def _libpython():
    """The shared libpython of this interpreter (pythonfmu's binary expects the
    importing process to provide its symbols)."""
    import os
    import sysconfig

    path = os.path.join(sysconfig.get_config_var("LIBDIR") or "", sysconfig.get_config_var("INSTSONAME") or "")
    if ".so" not in path or not os.path.exists(path):
        pytest.skip(f"this Python has no shared libpython ({path!r})")
    return path


@pytest.fixture(scope="module")
def python_fmu(tmp_path_factory):
    import sys

    d = tmp_path_factory.mktemp("pyfmu")
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(REPO / "hil_tests" / "fmus" / "partner_load.py"), "-d", str(d)],
        check=True,
        capture_output=True,
        timeout=120,
    )
    return d / "PartnerLoad.fmu"


def test_a_pythonfmu_fmu_runs_in_the_rig_with_its_interpreter_preloaded(aea_bin, python_fmu, baseline, tmp_path):
    import os

    d = python_fmu.parent
    scen = scenario(d, "py", block(python_fmu.name, params={"p_nominal_w": 500.0}))
    # without the interpreter in the process: a clear load error before the run, exit 2
    r = simulate(aea_bin, scen, tmp_path / "bare", "--ems", "off")
    assert r.returncode == 2, r.stderr[-2000:]
    assert "PartnerLoad.fmu: binaries/linux64/PartnerLoad.so" in r.stderr and "undefined symbol" in r.stderr
    env = dict(os.environ, LD_PRELOAD=_libpython())
    r = subprocess.run(
        [str(aea_bin), "simulate", str(scen), "--init", "trim", "--until", "152", "--ems", "off", "--out", str(tmp_path / "py")],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    got = rows(tmp_path / "py")
    for a, b in list(zip(got, baseline))[1:]:
        assert abs(float(a["ife_power_kw"]) - float(b["ife_power_kw"]) - 0.5) < 0.01, a["t_s"]
