"""`aea_hil.faultrig` under its old name (the campaign's rig): `import faultrig` gives that
very module, its default scenario this checkout's `scenarios/paper.toml`."""

import pathlib
import sys

from aea_hil import faultrig as _module

_module.SCENARIO = pathlib.Path(__file__).resolve().parent.parent / "scenarios" / "paper.toml"
sys.modules[__name__] = _module
