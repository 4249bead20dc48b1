"""`aea_hil.e2e` under its old name (the suite's Profile 11, written apart from the Rust):
`import e2e` gives that very module."""

import sys

from aea_hil import e2e as _module

sys.modules[__name__] = _module
