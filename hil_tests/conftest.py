"""Shared fixtures of the pytest suite: where the Rust binaries are, the repo paths."""

import os
import pathlib
import subprocess

import pytest

# The pytester fixture (test_aea_hil.py runs the aea_hil plugin in a pytest of its own).
pytest_plugins = ["pytester"]

REPO = pathlib.Path(__file__).resolve().parent.parent
# The contract of this checkout, not the copy installed with aea_hil (which is the same file
# unless the venv is older than can_dbc/aea.dbc): set before aea_hil.contract is imported.
os.environ.setdefault("AEA_DBC", str(REPO / "can_dbc" / "aea.dbc"))

from aea_hil.contract import DBC_PATH  # noqa: E402

DBC = DBC_PATH  # the contract, as aea_hil.contract loads it
TARGET_DIR = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
if not TARGET_DIR.is_absolute():
    TARGET_DIR = REPO / TARGET_DIR


def skip_unless_realtime_possible(who: str):
    """Skips the calling test, with the reason, unless the rig can run in real time here:
    root (SCHED_FIFO, mlockall) and SCHED_FIFO on the platform. `who` says what needs it."""
    if os.geteuid() != 0:
        pytest.skip(f"{who} in real time: needs root (SCHED_FIFO, mlockall)")
    try:
        os.sched_get_priority_max(os.SCHED_FIFO)
    except (AttributeError, OSError):
        pytest.skip("no SCHED_FIFO on this platform")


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


class HubProcess:
    """A running `aea hub` (see the `start_hub` fixture)."""

    def __init__(self, proc: subprocess.Popen, host: str, port: int, channel: str):
        self.proc, self.host, self.port, self.channel = proc, host, port, channel
        self.final_stats = ""

    @property
    def url(self) -> str:
        return f"socketcand://{self.host}:{self.port}/{self.channel}"

    def bus(self, **kwargs):
        """A python-can client of this hub, through python-can's own socketcand interface."""
        import can

        return can.Bus(interface="socketcand", host=self.host, port=self.port, channel=self.channel, **kwargs)

    def stop(self) -> str:
        """SIGTERM, then the final statistics the hub printed on stderr."""
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        self.final_stats = err or ""
        return self.final_stats


@pytest.fixture
def start_hub(aea_bin):
    """Factory: `start_hub("--bitrate", "500000")` runs `aea hub --listen 127.0.0.1:0 ...`,
    waits for its ready line (no sleeps) and returns a HubProcess; all are stopped at teardown."""
    import re

    hubs = []

    def start(*args: str) -> HubProcess:
        proc = subprocess.Popen(
            [str(aea_bin), "hub", "--listen", "127.0.0.1:0", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = proc.stdout.readline()
        m = re.match(r"aea hub: listening on ([0-9.]+):(\d+) channel (\S+)", line)
        if not m:
            proc.kill()
            raise RuntimeError(f"aea hub did not start: {line!r} {proc.stderr.read()}")
        hub = HubProcess(proc, m.group(1), int(m.group(2)), m.group(3))
        hubs.append(hub)
        return hub

    yield start
    for h in hubs:
        h.stop()


@pytest.fixture(scope="session")
def can_echo_bin() -> pathlib.Path:
    """aea-can's responder example on any backend URL (env CAN_ECHO_BIN overrides)."""
    env = os.environ.get("CAN_ECHO_BIN")
    if env:
        return pathlib.Path(env)
    return _binary(TARGET_DIR / "debug" / "examples" / "can_echo", ["-p", "aea-can", "--example", "can_echo"])
