"""aea-hil from Python: the rig as test equipment drives it, and studies on a cluster.

- `aea_hil.Rig`: `aea run` as a context manager, joined on its bus with python-can; faults
  injected by name (`rig.inject("gen_fail", duration_s=0.5)`), waits on decoded signals
  (`rig.wait_for("EMS_Status.DegradedGen", timeout_s=1)`), the run's files
  (`rig.summary()`, `rig.trace()`, `rig.can_log()`, `rig.run_dir`); `Rig.join(run_dir)`
  joins a rig already running (module `aea_hil.rig`);
- `aea_hil.contract`: ids, fault kinds and value tables read from `aea.dbc` with cantools;
- `aea_hil.process.AeaRun`: the `aea run` process and its standard-input interface;
- `aea_hil.pytest_plugin`: the `rig` fixture (entry point `pytest11`, loaded by pytest);
- `aea_hil.sweep`: a study (`aea sweep`) on a Dask cluster;
- `aea_hil.campaign`, `aea_hil.faultrig`, `aea_hil.e2e`: the fault campaign (cases, criteria,
  runner), its rig and its E2E Profile 11 model; `aea_hil.schedule`: seeded random fault
  schedules from its cases; `aea_hil.soak` (`python -m aea_hil.soak`): the hour-long
  real-time soak; `aea_hil.fault_study` (`python -m aea_hil.fault_study`): the campaign as a
  sharded study with a JUnit report.

The rig itself is the `aea` binary (built from the Rust workspace); this package drives it.
Set `AEA` to the binary's path, or put `aea` on the PATH.
"""

import os
import shutil

__all__ = ["aea_binary", "Rig", "Injection", "Sample", "InjectError", "WaitForError", "RigJoinError",
           "RigRunError", "ContractError"]


def aea_binary() -> str:
    """The `aea` binary: `$AEA`, else `aea` on the PATH."""
    exe = os.environ.get("AEA") or shutil.which("aea")
    if not exe:
        raise FileNotFoundError("aea binary not found: set AEA=/path/to/aea or put aea on the PATH")
    return exe


def __getattr__(name: str):
    # Imported on first use, so that `python -m aea_hil.sweep` needs neither cantools nor
    # python-can (nor reads the DBC) on a Dask worker.
    if name in ("Rig", "Injection", "Sample", "InjectError", "WaitForError", "RigJoinError"):
        from . import rig

        return getattr(rig, name)
    if name == "RigRunError":
        from .process import RigRunError

        return RigRunError
    if name == "ContractError":
        from .contract import ContractError

        return ContractError
    raise AttributeError(f"module 'aea_hil' has no attribute {name!r}")
