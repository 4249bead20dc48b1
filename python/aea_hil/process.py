"""`aea run` as test equipment drives it: the one place that launches the rig's processes
(hub, EMS, plant), through `aea run`'s test-equipment interface (`tools/aea-harness/src/rig.rs`):

    aea run SCENARIO --mode lockstep|realtime --out DIR [--listen 127.0.0.1:0] [--keep-going]
        [--until S] [--init trim] [--can URL] [--rt-priority N] [--ems-cpu C --plant-cpu C]
        [--bitrate B] [--cyclictest off] [ARGS...]

- stdout: `aea run: test equipment joins at socketcand://127.0.0.1:PORT/vcan0` (embedded
  hub only), then `aea run: rig ready` once hub, EMS and plant are up;
- `DIR/rig.json`, written when ready and on every restart: the bus address, the shared
  memory name, and each process's pid, argv and log;
- stdin, one command a line: `restart ems` / `restart plant` (answered by
  `aea run: restarted NAME pid N`), `stop` (ends the run as SIGTERM does: children
  stopped, every file written);
- `--keep-going` (real time only): a node that dies does not end the run (its exits are
  listed in summary.json `node_exits`).

A node fault is done to the pid that rig.json names (SIGSTOP, SIGKILL, SIGTERM), then
`restart NAME` brings it back. `aea_hil.Rig` is this plus the bus; the fault campaign of
hil_tests uses this class directly.
"""

from __future__ import annotations

import json
import os
import pathlib
import queue
import re
import signal
import subprocess
import threading
import time

JOINS = re.compile(r"^aea run: test equipment joins at (\S+)")
READY = "aea run: rig ready"
RESTARTED = re.compile(r"^aea run: restarted (\w+) pid (\d+)")
MODES = ("lockstep", "realtime")


class RigRunError(RuntimeError):
    """`aea run` did not come up, or did not do what it was asked on stdin."""


def _alive(pid: int) -> bool:
    """True while `pid` runs (a zombie, killed but not yet reaped by aea run, is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False


class AeaRun:
    """One `aea run` process. `scenario` None: aea run's own default (`scenarios/paper.toml`
    relative to its working directory). `until_s`, `init`, `rt_priority`, `bitrate`: None
    leaves aea run's default. `can` None: the embedded hub on `listen`. `args`: more options
    of `aea run`, passed as they are."""

    def __init__(self, aea_bin, out: pathlib.Path, scenario: pathlib.Path | str | None = None,
                 mode: str = "realtime", until_s: float | None = None, init: str | None = "trim",
                 keep_going: bool = False, listen: str = "127.0.0.1:0", can: str | None = None,
                 bitrate: int | None = None, rt_priority: int | None = None,
                 cpus: tuple[int, int] | None = None, cyclictest: bool = False, args: tuple = ()):
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
        self.out = pathlib.Path(out)
        self.mode = mode
        self.argv = [str(aea_bin), "run"]
        if scenario is not None:
            self.argv.append(str(scenario))
        self.argv += ["--mode", mode, "--out", str(self.out)]
        if until_s is not None:
            self.argv += ["--until", str(until_s)]
        if init is not None:
            self.argv += ["--init", init]
        if keep_going:
            self.argv.append("--keep-going")
        if can is None:
            self.argv += ["--listen", listen]
        else:
            self.argv += ["--can", can]
        if bitrate is not None:
            self.argv += ["--bitrate", str(bitrate)]
        if mode == "realtime":
            if rt_priority is not None:
                self.argv += ["--rt-priority", str(rt_priority)]
            if cpus is not None:
                self.argv += ["--ems-cpu", str(cpus[0]), "--plant-cpu", str(cpus[1])]
            if not cyclictest:
                self.argv += ["--cyclictest", "off"]
        self.argv += [str(a) for a in args]
        self.p: subprocess.Popen | None = None
        self.lines: queue.Queue[str] = queue.Queue()
        self.stdout: list[str] = []
        self.url: str | None = can
        self.info: dict = {}

    # --- the run ---------------------------------------------------------------------
    def start(self, timeout_s: float = 120.0) -> str:
        """Starts `aea run` and waits until it reports the rig ready; returns the bus URL."""
        self.out.mkdir(parents=True, exist_ok=True)
        self.p = subprocess.Popen(self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=open(self.out / "run.log", "a"), text=True, bufsize=1)
        threading.Thread(target=self._read, daemon=True).start()
        deadline = time.time() + timeout_s
        try:
            while True:
                line = self._next(deadline)
                m = JOINS.match(line)
                if m:
                    self.url = m.group(1)
                elif line.startswith(READY):
                    break
            if self.url is None:
                raise RigRunError(f"aea run named no bus to join before '{READY}'")
            self.info = self._rig_json()
        except BaseException:
            self.p.terminate()  # its children follow it (PR_SET_PDEATHSIG)
            self.p.wait(30)
            raise
        return self.url

    def _read(self):
        for line in self.p.stdout:
            line = line.rstrip("\n")
            self.stdout.append(line)
            if line:
                self.lines.put(line)
        self.lines.put("")  # EOF

    def _next(self, deadline: float) -> str:
        try:
            line = self.lines.get(timeout=max(0.0, deadline - time.time()))
        except queue.Empty:
            raise RigRunError(f"aea run: no answer in time; stdout {self.stdout[-5:]}, "
                              f"run.log {self._log_tail()}") from None
        if line == "":  # its stdout closed: it is ending
            try:
                self.p.wait(max(1.0, deadline - time.time()))
            except subprocess.TimeoutExpired:
                raise RigRunError(f"aea run closed its stdout but kept running: {self._log_tail()}") from None
            raise RigRunError(f"aea run exited with {self.p.returncode}: {self._log_tail()}")
        return line

    def _log_tail(self) -> str:
        try:
            return (self.out / "run.log").read_text()[-1500:]
        except OSError:
            return ""

    def _rig_json(self) -> dict:
        info = json.loads((self.out / "rig.json").read_text())
        if info.get("schema_version") != 1:
            raise RigRunError(f"rig.json schema_version {info.get('schema_version')}, expected 1")
        return info

    def _send(self, command: str):
        self.p.stdin.write(command + "\n")
        self.p.stdin.flush()

    def stop(self, timeout_s: float = 180.0) -> int:
        """`stop` on stdin (the run ends as on SIGTERM: children stopped, files written); the
        run's exit status."""
        if self.p.poll() is None:
            for name in self.info.get("processes", {}):
                self.signal(name, signal.SIGCONT)  # a frozen node cannot stop
            try:
                self._send("stop")
            except (BrokenPipeError, OSError):
                pass
        try:
            return self.p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.p.terminate()
            return self.p.wait(30)

    def alive(self) -> bool:
        return self.p is not None and self.p.poll() is None

    # --- the nodes -------------------------------------------------------------------
    def pid(self, name: str) -> int:
        return int(self.info["processes"][name]["pid"])

    def node_alive(self, name: str) -> bool:
        return _alive(self.pid(name))

    def signal(self, name: str, sig):
        if self.node_alive(name):
            os.kill(self.pid(name), sig)

    def _wait_gone(self, name: str, timeout_s: float):
        deadline = time.time() + timeout_s
        while self.node_alive(name):
            if time.time() > deadline:
                raise RigRunError(f"{name} (pid {self.pid(name)}) still running {timeout_s} s after the signal")
            time.sleep(0.01)

    def kill(self, name: str):
        """SIGKILL to the node; returns once it is gone."""
        self.signal(name, signal.SIGKILL)
        self._wait_gone(name, 5.0)

    def terminate(self, name: str, timeout_s: float = 10.0):
        """SIGTERM to the node (its orderly stop); returns once it is gone."""
        self.signal(name, signal.SIGCONT)
        self.signal(name, signal.SIGTERM)
        try:
            self._wait_gone(name, timeout_s)
        except RigRunError:
            self.kill(name)

    def restart(self, name: str, timeout_s: float = 30.0):
        """`restart NAME` on stdin; returns once aea run reports the new pid and rig.json has it."""
        old = self.pid(name)
        self._send(f"restart {name}")
        deadline = time.time() + timeout_s
        while True:
            m = RESTARTED.match(self._next(deadline))
            if m and m.group(1) == name:
                new = int(m.group(2))
                break
        while True:
            self.info = self._rig_json()
            if self.pid(name) == new:
                break
            if time.time() > deadline:
                raise RigRunError(f"rig.json still names pid {self.pid(name)} for {name} (was {old}, now {new})")
            time.sleep(0.01)

    def node_exits(self) -> list[dict]:
        """summary.json `node_exits` of a finished run (nodes that died during it)."""
        try:
            return json.loads((self.out / "summary.json").read_text()).get("node_exits", [])
        except (OSError, ValueError):
            return []
