"""The soak: the whole rig in real time for an hour (or `--minutes M`) under a seeded random
fault schedule, with the resident memory, open files and shared-memory segments of every
process of the rig sampled each minute; at the end, nothing may have grown and no frame the
hub carried may be missing from the recording.

    python -m aea_hil.soak --minutes 60 --out DIR [--seed 1] [--aea target/release/aea]

- The rig: `aea run --mode realtime --init trim --keep-going` with the embedded userspace
  hub at 500 kbit/s, the loops SCHED_FIFO 50 pinned one per core (as the fault campaign's
  rig, `aea_hil.faultrig.Rig`, which joins its bus with python-can); the scenario
  `DIR/scenario/soak.toml`, written from `--scenario` (default `scenarios/paper.toml`): the
  same aircraft and day, its mission's test phase flown again and again (each lap joined to
  the next by a 30 s linear transition) until the soak's end.
- The faults: `aea_hil.schedule.draw(seed, span_s=...)`, the campaign's bus and plant
  faults (TEST_FaultCmd through python-can; kind, target, start, duration drawn from the
  seed), each judged by its campaign case's criteria (`campaign.run_case`) at its time.
- The samples (`--sample-s`, default 60, between faults, never during one), for each
  process of rig.json (the supervisor `aea run`, hub, EMS, plant): VmRSS
  (/proc/PID/status), open file descriptors (/proc/PID/fd), those open on iceoryx2's files
  (/tmp/iceoryx2), the /dev/shm segments it maps (/proc/PID/maps); and the rig's iceoryx2
  instance: its nodes (/tmp/iceoryx2/nodes whose node.details name `aea-hil/<shm>/`), the
  files under them, the /dev/shm segments its processes map together.
- The verdict (`judge`): from the reference sample (the first at or after `--ref-s`,
  default 300 s: minute 5) to the last, for every process: RSS at the end at most the
  reference's plus max(`--rss-margin` (5 %) of it, `--rss-slack-kb` (2048 kB)), plus, for
  the supervisor only, the trace rows its telemetry recorder keeps for the summary (rows x
  columns x 4 bytes: a record of the run, by design); file descriptors, iceoryx2 descriptors
  and /dev/shm segments equal; the instance's counts equal; no process restarted. The
  recorder: can.log lines == frames the hub carried == frames it recorded, no tap drops,
  `aea run` ended with 0 and no node ended during the run. Every scheduled fault applied
  (its FIU_FaultAck as the case expects) and judged by its case's criteria.
- The files: `DIR/soak.json` (configuration, schedule with each fault's result, samples,
  verdict) and `DIR/soak.md` (the table of the samples and the verdict); the run's own
  files in `DIR/run/`; the candump slice of each failing fault in `DIR/failed_cases/`.

Exit status 0 when every check holds, 1 when one fails, 2 on bad input.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import pathlib
import re
import sys
import time
import tomllib

LAP_TRANSITION_S = 30.0
IOX2_ROOT = pathlib.Path("/tmp/iceoryx2")
DEV_SHM = pathlib.Path("/dev/shm")
# Columns of the telemetry recorder's trace rows are f32 (tools/aea-harness recorder.rs).
TRACE_VALUE_BYTES = 4


class SoakInputError(ValueError):
    """Bad input: the message names the file or option and what was expected."""


# --- the scenario -------------------------------------------------------------------------

def soak_scenario(base: pathlib.Path, out_dir: pathlib.Path, span_s: float) -> tuple[pathlib.Path, float, float]:
    """Writes `out_dir/soak.toml` + `soak_mission.csv`: `base`'s scenario with its mission's test
    phase flown in laps until `span_s` after the test start. Returns (path, test start s,
    end s)."""
    try:
        text = base.read_text()
        cfg = tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise SoakInputError(f"{base}: {e}") from None
    try:
        start = float(cfg["enable"]["ips_s"])
        end = float(cfg["timing"]["end_s"])
        mission = base.parent / cfg["mission"]
    except (KeyError, TypeError, ValueError) as e:
        raise SoakInputError(f"{base}: field {e}: expected enable.ips_s, timing.end_s and mission") from None
    try:
        lines = [ln for ln in mission.read_text().splitlines() if ln and not ln.startswith("#")]
    except OSError as e:
        raise SoakInputError(f"{mission}: {e}") from None
    header, rows = lines[0], list(csv.reader(lines[1:]))
    lap = [r for r in rows if start <= float(r[0]) <= end]
    if len(lap) < 2:
        raise SoakInputError(f"{mission}: expected mission rows between the test start {start} s and end {end} s")
    lap_s = float(lap[-1][0]) - float(lap[0][0])
    new_end = start + span_s
    buf = io.StringIO()
    buf.write(f"# written by aea_hil.soak from {mission.name}: its test phase in laps, "
              f"{LAP_TRANSITION_S:g} s linear transitions between\n{header}\n")
    w = csv.writer(buf, lineterminator="\n")
    k = 0
    while True:
        shift = k * (lap_s + LAP_TRANSITION_S)
        for r in lap:
            w.writerow([f"{float(r[0]) + shift:.3f}".rstrip("0").rstrip("."), *r[1:]])
        if start + shift + lap_s >= new_end:
            break
        k += 1
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "soak_mission.csv").write_text(buf.getvalue())
    toml = re.sub(r'(?m)^mission\s*=.*$', 'mission = "soak_mission.csv"', text, count=1)
    toml = re.sub(r'(?m)^end_s\s*=.*$', f"end_s = {new_end:.1f}", toml, count=1)
    toml = re.sub(r'(?m)^name\s*=.*$', f'name = "soak-{cfg.get("name", base.stem)}"', toml, count=1)
    path = out_dir / "soak.toml"
    path.write_text(f"# written by aea_hil.soak from {base}\n{toml}")
    return path, start, new_end


# --- the samples --------------------------------------------------------------------------

def _status_kb(pid: int, key: str) -> int | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _fd_kind(target: str) -> str:
    """An fd's target without the inode of a socket or a pipe (`socket:[123]` -> `socket`)."""
    return re.sub(r":\[\d+\]$", "", target)


def _read_process(pid: int) -> dict | None:
    rss = _status_kb(pid, "VmRSS")
    if rss is None:
        return None
    targets = []
    try:
        for fd in os.scandir(f"/proc/{pid}/fd"):
            try:
                targets.append(os.readlink(fd.path))
            except OSError:
                pass  # closed between the listing and the read
        segs = set()
        with open(f"/proc/{pid}/maps") as f:
            for line in f:
                p = line.split(maxsplit=5)
                if len(p) == 6 and p[5].startswith(str(DEV_SHM) + "/"):
                    segs.add(p[5].strip())
    except OSError:
        return None
    iox2 = sum(1 for t in targets if t.startswith(str(IOX2_ROOT) + "/"))
    return {"pid": pid, "rss_kb": rss, "fds": len(targets), "iox2_fds": iox2, "shm_segments": len(segs),
            "fd_targets": sorted(_fd_kind(t) for t in targets), "_segs": sorted(segs)}


def process_sample(pid: int, reads: int = 5, apart_s: float = 0.1) -> dict | None:
    """VmRSS (kB), open fds, fds on iceoryx2's files, /dev/shm segments mapped; None if gone.
    The handles are the least of `reads` reads `apart_s` apart: a handle a process holds for
    a moment (the supervisor lists /tmp/iceoryx2/nodes every few seconds, opening each node's
    files in turn) is not counted, a handle it keeps is in every read."""
    best = None
    for i in range(reads):
        r = _read_process(pid)
        if r is None:
            return None
        if best is None or (r["fds"], r["iox2_fds"], r["shm_segments"]) < (best["fds"], best["iox2_fds"],
                                                                          best["shm_segments"]):
            r["rss_kb"] = r["rss_kb"] if best is None else max(best["rss_kb"], r["rss_kb"])
            best = r
        else:
            best["rss_kb"] = max(best["rss_kb"], r["rss_kb"])
        if i + 1 < reads:
            time.sleep(apart_s)
    return best


def instance_sample(shm: str, segs: set[str]) -> dict:
    """The rig's iceoryx2 instance: its nodes, the files under them, the /dev/shm segments its
    processes map (and every /dev/shm entry, which other programs share)."""
    nodes = files = 0
    tag = f'name = "aea-hil/{shm}/'
    try:
        for d in (IOX2_ROOT / "nodes").iterdir():
            det = d / "iox2_node.details"
            try:
                if tag not in det.read_text():
                    continue
            except OSError:
                continue
            nodes += 1
            files += sum(1 for _ in d.iterdir())
    except OSError:
        pass
    try:
        dev_shm_all = sum(1 for _ in DEV_SHM.iterdir())
    except OSError:
        dev_shm_all = None
    return {"iox2_nodes": nodes, "iox2_node_files": files, "shm_segments": len(segs), "dev_shm_entries": dev_shm_all}


def sample(t0: float, info: dict, self_pid: int | None = None) -> dict:
    """One sample of every process rig.json names (`supervisor_pid` + `processes`)."""
    pids = {"supervisor": int(info["supervisor_pid"])}
    pids.update({n: int(p["pid"]) for n, p in sorted(info["processes"].items())})
    procs, segs = {}, set()
    for name, pid in pids.items():
        s = process_sample(pid)
        if s is None:
            procs[name] = {"pid": pid, "gone": True}
            continue
        segs.update(s.pop("_segs"))
        procs[name] = s
    out = {"t_s": round(time.time() - t0, 1), "processes": procs, "instance": instance_sample(info["shm"], segs)}
    if self_pid is not None:
        out["soak_rss_kb"] = _status_kb(self_pid, "VmRSS")
    return out


# --- the verdict --------------------------------------------------------------------------

EQUAL_METRICS = ("fds", "iox2_fds", "shm_segments")
INSTANCE_METRICS = ("iox2_nodes", "iox2_node_files", "shm_segments")


def judge(samples: list[dict], ref_s: float = 300.0, rss_margin: float = 0.05, rss_slack_kb: int = 2048,
          allow_kb: dict[str, float] | None = None) -> dict:
    """Nothing grows from the reference sample (the first at or after `ref_s`) to the last:
    per process RSS_end <= RSS_ref + max(rss_margin * RSS_ref, rss_slack_kb) + allow_kb[name],
    fds / iox2 fds / shm segments equal, the same pid; the instance's counts equal. Returns
    {"ok", "ref_t_s", "end_t_s", "failures": [...], "rows": {process: {metric: (ref, end, limit)}}}."""
    allow_kb = allow_kb or {}
    if len(samples) < 2:
        return {"ok": False, "failures": [f"{len(samples)} sample(s): at least 2 needed"], "rows": {}}
    ref = next((s for s in samples if s["t_s"] >= ref_s), None)
    end = samples[-1]
    if ref is None or ref is end:
        return {"ok": False, "failures": [f"no sample between the reference time {ref_s} s and the last "
                                          f"({end['t_s']} s): the soak was too short"], "rows": {}}
    failures, rows = [], {}
    for name, r in ref["processes"].items():
        e = end["processes"].get(name)
        row = rows[name] = {}
        if r.get("gone") or e is None or e.get("gone"):
            failures.append(f"{name}: not running at the {'reference' if r.get('gone') else 'end'}")
            continue
        if e["pid"] != r["pid"]:
            failures.append(f"{name}: pid {r['pid']} at {ref['t_s']} s, {e['pid']} at {end['t_s']} s (restarted)")
        allow = allow_kb.get(name, 0.0)
        limit = r["rss_kb"] + max(rss_margin * r["rss_kb"], rss_slack_kb) + allow
        row["rss_kb"] = (r["rss_kb"], e["rss_kb"], round(limit))
        if e["rss_kb"] > limit:
            failures.append(f"{name}: RSS grew from {r['rss_kb']} kB at {ref['t_s']} s to {e['rss_kb']} kB at "
                            f"{end['t_s']} s (limit {limit:.0f} kB"
                            + (f", of which {allow:.0f} kB its trace rows" if allow else "") + ")")
        for m in EQUAL_METRICS:
            row[m] = (r[m], e[m], r[m])
            if e[m] != r[m]:
                extra = ""
                if m == "fds" and "fd_targets" in r and "fd_targets" in e:
                    added = _minus(e["fd_targets"], r["fd_targets"])
                    gone = _minus(r["fd_targets"], e["fd_targets"])
                    extra = f" (opened since: {added or 'none'}; closed since: {gone or 'none'})"
                failures.append(f"{name}: {m} {r[m]} at {ref['t_s']} s, {e[m]} at {end['t_s']} s{extra}")
    row = rows["iceoryx2 instance"] = {}
    for m in INSTANCE_METRICS:
        a, b = ref["instance"][m], end["instance"][m]
        row[m] = (a, b, a)
        if a != b:
            failures.append(f"iceoryx2 instance: {m} {a} at {ref['t_s']} s, {b} at {end['t_s']} s")
    return {"ok": not failures, "ref_t_s": ref["t_s"], "end_t_s": end["t_s"], "failures": failures, "rows": rows}


def _minus(a: list[str], b: list[str]) -> list[str]:
    """The items of `a` not in `b`, counted (multiset difference)."""
    rest = list(b)
    out = []
    for x in a:
        if x in rest:
            rest.remove(x)
        else:
            out.append(x)
    return out


def recorder_failures(rec: dict) -> list[str]:
    """The campaign's recorder check of one run (`faultrig.Rig.stop`'s record)."""
    out = []
    if not (rec["can_log_lines"] == rec["hub_frames"] == rec["recorded"]):
        out.append(f"recorder: can.log {rec['can_log_lines']} lines, hub carried {rec['hub_frames']} frames, "
                   f"recorded {rec['recorded']}")
    if rec["tap_drops"]:
        out.append(f"recorder: {rec['tap_drops']} tap drops")
    if rec["codes"].get("run") != 0:
        out.append(f"aea run ended with {rec['codes'].get('run')}")
    if rec.get("node_exits"):
        out.append(f"nodes ended during the run: {rec['node_exits']}")
    return out


# --- the soak -----------------------------------------------------------------------------

def run_soak(aea: str, out: pathlib.Path, minutes: float, seed: int = 1, scenario: pathlib.Path | None = None,
             sample_s: float = 60.0, ref_s: float = 300.0, gap_s: tuple[float, float] = (10.0, 50.0),
             rss_margin: float = 0.05, rss_slack_kb: int = 2048, rt_priority: int = 50,
             progress: bool = True) -> dict:
    """Runs the soak; writes DIR/soak.json and DIR/soak.md; returns the soak.json content."""
    import logging

    from . import campaign, schedule
    from .faultrig import Rig

    # python-can's socketcand client warns of every TCP read that ends inside a frame (an
    # ordinary stream at 1,200 frames/s), as aea_hil.rig quietens it.
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)

    span_s = minutes * 60.0
    if not span_s > 0:
        raise SoakInputError(f"--minutes {minutes}: expected a duration above 0")
    if not 0 < sample_s <= span_s:
        raise SoakInputError(f"--sample-s {sample_s}: expected a period in (0, the soak's {span_s:g} s]")
    out = out.resolve()
    scenario = (scenario or pathlib.Path("scenarios/paper.toml")).resolve()
    scen_path, test_start, end_s = soak_scenario(scenario, out / "scenario", span_s + 120.0)
    plan = schedule.draw(seed, span_s=span_s - 15.0, gap_s=gap_s)
    rig = Rig(aea, out / "run", until_s=end_s, scenario=scen_path, keep_s=120.0, rt_priority=rt_priority)
    rig.stop_timeout_s = 600.0  # an hour's summary, MF4 and report
    samples, faults = [], []
    campaign.ARTIFACTS = out / "failed_cases"
    log = (lambda m: print(f"aea_hil.soak: {m}", file=sys.stderr, flush=True)) if progress else (lambda m: None)
    log(f"{len(plan)} faults scheduled over {span_s:g} s (seed {seed}); samples every {sample_s:g} s")
    rig.start()
    info = rig.run.info
    t0 = rig.t0
    next_sample, i = 0.0, 0
    try:
        while True:
            now = time.time() - t0
            if now >= span_s:
                break
            if now >= next_sample:
                samples.append(sample(t0, rig.run._rig_json(), os.getpid()))
                next_sample += sample_s
                s = samples[-1]
                log(f"t {s['t_s']:.0f} s: " + ", ".join(f"{n} {p.get('rss_kb', '-')} kB {p.get('fds', '-')} fds"
                                                        for n, p in s["processes"].items()))
                continue
            if i < len(plan) and now >= plan[i].start_s:
                e = plan[i]
                res = campaign.run_case(rig, schedule.case_of(e))
                faults.append({**e.to_dict(), "started_s": res.injected, "passed": res.passed,
                               "errors": res.errors, "notes": res.notes,
                               "detected_s": res.detected, "recovered_s": res.recovered})
                log(f"fault {i + 1}/{len(plan)} {e.case} {e.duration_s:g} s at {res.injected:.1f} s: "
                    f"{'PASS' if res.passed else 'FAIL ' + '; '.join(res.errors)}")
                i += 1
                continue
            wake = min(next_sample, plan[i].start_s if i < len(plan) else span_s, span_s)
            time.sleep(max(0.0, min(1.0, wake - now)))
        samples.append(sample(t0, rig.run._rig_json(), os.getpid()))  # the end
    finally:
        rec = rig.stop()
    from .faultrig import candump_slice

    for f in faults:  # the candump slice of each failing fault, as the campaign leaves them
        if not f["passed"] and f["started_s"] is not None:
            a = t0 + f["started_s"]
            candump_slice(out / "run" / "can.log", a - 0.5, a + f["duration_s"] + 5.0,
                          out / "failed_cases" / f"{f['id']}.log")
    with open(out / "run" / "trace.csv") as f:
        columns = len(f.readline().split(","))
    period = float(tomllib.loads(scen_path.read_text()).get("timing", {}).get("trace_period_s", 0.1))
    verdict = judge(samples, ref_s, rss_margin, rss_slack_kb, allow_kb={})
    trace_kb = 0.0
    if verdict.get("ref_t_s") is not None:
        trace_kb = (verdict["end_t_s"] - verdict["ref_t_s"]) / period * columns * TRACE_VALUE_BYTES / 1024.0
        verdict = judge(samples, ref_s, rss_margin, rss_slack_kb, allow_kb={"supervisor": trace_kb})
    rec_fail = recorder_failures(rec)
    fault_fail = [f"fault {f['index']} {f['case']}: {'; '.join(f['errors'])}" for f in faults if not f["passed"]]
    if len(faults) < len(plan):
        fault_fail.append(f"only {len(faults)} of {len(plan)} scheduled faults ran")
    report = {
        "command": {"aea": aea, "minutes": minutes, "seed": seed, "scenario": str(scenario), "sample_s": sample_s,
                    "ref_s": ref_s, "gap_s": list(gap_s), "rss_margin": rss_margin, "rss_slack_kb": rss_slack_kb,
                    "rt_priority": rt_priority},
        "rig": {"scenario": str(scen_path), "test_start_s": test_start, "until_s": end_s, "shm": info.get("shm"),
                "t0": t0,  # the rig's start, epoch s: the times above are relative to it
                "run_dir": str(out / "run"), "rig_json": info},
        "criterion": (f"per process, from the first sample at or after {ref_s:g} s to the last: RSS within "
                      f"max({100 * rss_margin:g} %, {rss_slack_kb} kB) of the reference (the supervisor plus its "
                      f"trace rows, {columns} columns x {TRACE_VALUE_BYTES} B every {period:g} s); fds, iceoryx2 fds, "
                      "/dev/shm segments and the iceoryx2 instance's nodes and files equal; no restart"),
        "supervisor_trace_allowance_kb": round(trace_kb),
        "samples": samples,
        "growth": verdict,
        "recorder": rec,
        "recorder_failures": rec_fail,
        "faults": faults,
        "fault_failures": fault_fail,
        "faults_applied": sum(1 for f in faults if not any(x.startswith("injection") for x in f["errors"])),
        "faults_passed": sum(1 for f in faults if f["passed"]),
        "ok": verdict["ok"] and not rec_fail and not fault_fail,
    }
    (out / "soak.json").write_text(json.dumps(report, indent=1, default=str))
    (out / "soak.md").write_text(markdown(report))
    return report


def markdown(r: dict) -> str:
    """The short table of a soak's samples and its verdict."""
    names = list(r["samples"][0]["processes"]) if r["samples"] else []
    lines = [f"# Soak: {r['command']['minutes']:g} min, seed {r['command']['seed']}", "",
             f"Criterion: {r['criterion']}.", "",
             "Each cell: RSS kB / open fds / iceoryx2 fds / /dev/shm segments mapped. Instance: iceoryx2 "
             "nodes / files under them / segments its processes map.", "",
             "| t s | " + " | ".join(names) + " | instance |",
             "|---|" + "---|" * (len(names) + 1)]
    for s in r["samples"]:
        cells = []
        for n in names:
            p = s["processes"].get(n, {})
            cells.append("gone" if p.get("gone") else f"{p['rss_kb']} / {p['fds']} / {p['iox2_fds']} / {p['shm_segments']}")
        i = s["instance"]
        lines.append(f"| {s['t_s']:.0f} | " + " | ".join(cells)
                     + f" | {i['iox2_nodes']} / {i['iox2_node_files']} / {i['shm_segments']} |")
    rec = r["recorder"]
    g = r["growth"]
    lines += ["", f"- growth (reference {g.get('ref_t_s')} s, end {g.get('end_t_s')} s): "
              + ("nothing grew" if g["ok"] else "; ".join(g["failures"])),
              f"- recorder: hub carried {rec['hub_frames']} frames, recorded {rec['recorded']}, can.log "
              f"{rec['can_log_lines']} lines, tap drops {rec['tap_drops']}, client drops {rec.get('client_drops')}; "
              f"aea run exit {rec['codes'].get('run')}; node exits {rec.get('node_exits')}"
              + ("" if not r["recorder_failures"] else " -- FAIL: " + "; ".join(r["recorder_failures"])),
              f"- faults: {len(r['faults'])} run, {r['faults_applied']} applied, {r['faults_passed']} passed their "
              f"campaign criteria; hub FIU counters {rec.get('faults')}"
              + ("" if not r["fault_failures"] else " -- FAIL: " + "; ".join(r["fault_failures"])),
              f"- verdict: {'PASS' if r['ok'] else 'FAIL'}", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m aea_hil.soak", description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="how long the rig runs (default 60)")
    ap.add_argument("--out", required=True, help="the soak's directory")
    ap.add_argument("--seed", type=int, default=1, help="the fault schedule's seed (default 1)")
    ap.add_argument("--aea", default=None, help="the aea binary (default $AEA, else aea on the PATH)")
    ap.add_argument("--scenario", default="scenarios/paper.toml", help="the scenario flown in laps")
    ap.add_argument("--sample-s", type=float, default=60.0, help="sampling period, s (default 60)")
    ap.add_argument("--ref-s", type=float, default=300.0, help="the reference sample's time, s (default 300)")
    ap.add_argument("--gap-s", type=float, nargs=2, default=(10.0, 50.0), metavar=("LOW", "HIGH"),
                    help="the gap between faults is drawn in [LOW, HIGH] s (default 10 50)")
    ap.add_argument("--rss-margin", type=float, default=0.05, help="RSS growth allowed, fraction (default 0.05)")
    ap.add_argument("--rss-slack-kb", type=int, default=2048, help="RSS growth allowed at least, kB (default 2048)")
    ap.add_argument("--rt-priority", type=int, default=50, help="SCHED_FIFO priority of the loops (0: none)")
    a = ap.parse_args(argv)
    from . import aea_binary

    try:
        aea = a.aea or aea_binary()
        if not pathlib.Path(aea).is_file():
            raise SoakInputError(f"--aea {aea}: no such file")
        if not pathlib.Path(a.scenario).is_file():
            raise SoakInputError(f"--scenario {a.scenario}: no such file")
        if a.ref_s >= a.minutes * 60.0:
            raise SoakInputError(f"--ref-s {a.ref_s}: expected a time before the soak's end ({a.minutes * 60:g} s)")
        r = run_soak(aea, pathlib.Path(a.out), a.minutes, a.seed, pathlib.Path(a.scenario), a.sample_s, a.ref_s,
                     tuple(a.gap_s), a.rss_margin, a.rss_slack_kb, a.rt_priority)
    except (SoakInputError, FileNotFoundError) as e:
        print(f"aea_hil.soak: error: {e}", file=sys.stderr)
        return 2
    print(markdown(r))
    return 0 if r["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
