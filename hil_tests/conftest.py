"""Shared fixtures of the pytest suite: where the Rust binaries are, the repo paths."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
DBC = REPO / "can_dbc" / "aea.dbc"
TARGET_DIR = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
if not TARGET_DIR.is_absolute():
    TARGET_DIR = REPO / TARGET_DIR


def _binary(path: pathlib.Path, build_args: list[str]) -> pathlib.Path:
    """A built binary; built with cargo first when missing (the Makefile builds them all)."""
    if not path.exists():
        subprocess.run(["cargo", "build", "-q", *build_args], cwd=REPO, check=True)
    return path


@pytest.fixture(scope="session")
def aea_bin() -> pathlib.Path:
    """The `aea` CLI (env AEA_BIN overrides)."""
    env = os.environ.get("AEA_BIN")
    if env:
        return pathlib.Path(env)
    return _binary(TARGET_DIR / "debug" / "aea", ["-p", "aea-cli", "--bin", "aea"])


@pytest.fixture(scope="session")
def vectors_bin() -> pathlib.Path:
    """The codec's test-vector tool (can_dbc/examples/vectors.rs)."""
    return _binary(TARGET_DIR / "debug" / "examples" / "vectors", ["-p", "can_dbc", "--example", "vectors"])


@pytest.fixture(scope="session")
def dbc_path() -> pathlib.Path:
    return DBC
