"""The pytest plugin of aea_hil (entry point `pytest11`, so loaded by every pytest of an
environment where the package is installed): a `rig` fixture, one `aea_hil.Rig` per test,
started before the test and stopped after it, its files kept.

    import pytest

    @pytest.mark.aea_rig(scenario="scenarios/paper.toml", mode="realtime")
    def test_gen_fail_is_seen_by_the_ems(rig):
        rig.inject("gen_fail", duration_s=0.5)
        rig.wait_for("EMS_Status.DegradedGen", timeout_s=1)

The marker `aea_rig` takes any keyword of `aea_hil.Rig` (scenario, mode, until_s, init,
keep_going, rt_priority, cpus, bitrate, args); a relative scenario path is looked up from
the working directory, then from the test file's directory and each of its parents.
Command-line options give the defaults the marker overrides: `--aea-bin PATH` (else
`$AEA`, else `aea` on the PATH; a suite may override the `aea_bin` fixture instead),
`--aea-scenario`, `--aea-mode`, `--aea-rt-priority`, and `--aea-out DIR` (each test's run
in `DIR/<test name>/`; default: the test's `tmp_path/run`).
"""

from __future__ import annotations

import pathlib
import re

import pytest


def pytest_addoption(parser):
    g = parser.getgroup("aea_hil", "aea-hil rig (the rig fixture)")
    g.addoption("--aea-bin", default=None, help="the aea binary (default: $AEA, else aea on the PATH)")
    g.addoption("--aea-scenario", default=None, help="default scenario of the rig fixture")
    g.addoption("--aea-mode", default=None, choices=["realtime", "lockstep"],
                help="default mode of the rig fixture (else realtime)")
    g.addoption("--aea-rt-priority", default=None, type=int,
                help="SCHED_FIFO priority of the rig's loops in real time (0: normal scheduler; default: aea run's)")
    g.addoption("--aea-out", default=None, help="keep each test's run in DIR/<test name>/ (default: tmp_path/run)")


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "aea_rig(**kwargs): the keywords of aea_hil.Rig for the rig fixture (scenario, mode, ...)")


def _scenario(path: str, test_file: pathlib.Path) -> pathlib.Path:
    p = pathlib.Path(path)
    if p.is_absolute() or p.is_file():
        return p
    for d in [test_file.parent, *test_file.parent.parents]:
        if (d / p).is_file():
            return d / p
    raise FileNotFoundError(f"aea_rig scenario {path}: not found from the working directory nor from {test_file.parent}"
                            " or its parents")


@pytest.fixture(scope="session")
def aea_bin(pytestconfig):
    """The `aea` binary: `--aea-bin`, else `$AEA`, else `aea` on the PATH."""
    from aea_hil import aea_binary

    return pytestconfig.getoption("aea_bin") or aea_binary()


@pytest.fixture
def rig(request, aea_bin, tmp_path):
    """A running `aea_hil.Rig` (keywords from the `aea_rig` marker, defaults from the options)."""
    from aea_hil import Rig

    cfg = request.config
    kwargs: dict = {}
    if cfg.getoption("aea_scenario"):
        kwargs["scenario"] = cfg.getoption("aea_scenario")
    kwargs["mode"] = cfg.getoption("aea_mode") or "realtime"
    if cfg.getoption("aea_rt_priority") is not None:
        kwargs["rt_priority"] = cfg.getoption("aea_rt_priority")
    marker = request.node.get_closest_marker("aea_rig")
    if marker is not None:
        if marker.args:
            raise TypeError("aea_rig: keywords only (scenario=..., mode=...)")
        kwargs.update(marker.kwargs)
    if kwargs.get("scenario") is not None:
        kwargs["scenario"] = _scenario(str(kwargs["scenario"]), pathlib.Path(str(request.node.path)))
    out = cfg.getoption("aea_out")
    if out:
        run_dir = pathlib.Path(out) / re.sub(r"[^\w.-]+", "_", request.node.name)
    else:
        run_dir = tmp_path / "run"
    with Rig(out=run_dir, aea=aea_bin, **kwargs) as r:
        yield r
