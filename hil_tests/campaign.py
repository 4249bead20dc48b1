"""`aea_hil.campaign` under its old name (the fault campaign's cases, criteria and runner):
`import campaign` gives that very module, writing its tables to `hil_tests/artifacts`."""

import pathlib
import sys

import faultrig  # noqa: F401 - sets the rig's default scenario to this checkout's
from aea_hil import campaign as _module

_module.ARTIFACTS = pathlib.Path(__file__).resolve().parent / "artifacts"
sys.modules[__name__] = _module
