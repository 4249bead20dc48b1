"""The fault campaign as a seeded study: random fault schedules drawn from the campaign's
cases over the shipped missions, sharded like `aea sweep`, each case judged by the
campaign's criteria, with a JUnit XML report that CI systems read.

    python -m aea_hil.fault_study --out DIR [--seed 7] [--per-scenario 12]
        [--scenario scenarios/paper.toml ...] [--shard I/N | --shards N] [--aea PATH] [--list]
    python -m aea_hil.fault_study merge DIR... --out DIR

- The schedule (`aea_hil.schedule.draw`): per scenario (default the shipped missions:
  paper, mild, engine_out), `--per-scenario` faults (fewer when the mission's test phase
  ends first), each one of the campaign's bus and plant faults (`campaign.CASES_A` with a
  TEST_FaultCmd: kind and target), a start (s since the rig's test start, the next after
  the previous fault's end, its recovery and a gap drawn in `--gap-s`) and a duration drawn
  from the seed. Same seed and options, same schedule (`DIR/schedule.json`).
- Shards: `--shard I/N` runs the entries whose index is I modulo N (as `aea sweep`); without
  it, `SLURM_ARRAY_TASK_ID` of `SLURM_ARRAY_TASK_COUNT` (or `--shards N`) for a Slurm job
  array, `JOB_COMPLETION_INDEX` with `--shards N` for a Kubernetes Indexed Job. A shard runs
  one real-time rig per scenario (`aea run --mode realtime --init trim`, the campaign's
  `faultrig.Rig`), applies its faults at their scheduled starts through python-can and
  judges each with its campaign case's criteria (`campaign.run_case`); the rig's recorder
  check (can.log lines == frames the hub carried == recorded, no tap drops, exit 0, no node
  ended) is judged too. Complete cases are skipped when a shard runs again (each case's
  result is written then renamed: `DIR/cases/<id>.json`).
- Output: `DIR/junit.xml`, one <testcase> per scheduled fault of this directory's shard
  (classname `fault_study.<scenario>`, name the entry's id) with a <failure> carrying the
  criterion's message for each case that broke one (an entry without a result is an
  <error>), and a suite `fault_study.recorder` with one testcase per rig;
  `DIR/results.md` and `DIR/results.csv`, the table of the cases; the rigs' run directories
  under `DIR/rigs/`. `merge` joins shard directories of one schedule into one.

Exit status: 0 when every case of the directory passed, 1 when one failed, 2 on bad input.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import pathlib
import shutil
import sys
import time
import tomllib
import xml.etree.ElementTree as ET

SHIPPED = ("scenarios/paper.toml", "scenarios/mild.toml", "scenarios/engine_out.toml")
# The last fault must be over, recovered and judged before the mission's end: s.
END_MARGIN_S = 25.0


class StudyInputError(ValueError):
    """Bad input: names the option or file and what was expected."""


# --- the schedule ---------------------------------------------------------------------------

def test_phase(path: pathlib.Path) -> tuple[float, float]:
    """(test start, end) of a scenario, absolute s."""
    try:
        cfg = tomllib.loads(path.read_text())
        return float(cfg["enable"]["ips_s"]), float(cfg["timing"]["end_s"])
    except OSError as e:
        raise StudyInputError(f"{path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyInputError(f"{path}: {e}") from None
    except (KeyError, TypeError, ValueError) as e:
        raise StudyInputError(f"{path}: field {e}: expected enable.ips_s and timing.end_s") from None


def plan(scenarios: list[pathlib.Path], seed: int, per_scenario: int, gap_s: tuple[float, float]):
    """The study's whole schedule (every shard's): a list of `schedule.Entry`."""
    from . import schedule

    stems = [p.stem for p in scenarios]
    if len(set(stems)) != len(stems):
        raise StudyInputError(f"--scenario: two scenarios named alike ({', '.join(stems)}): expected distinct names")
    spans = {}
    for p in scenarios:
        start, end = test_phase(p)
        spans[p.stem] = end - start - END_MARGIN_S
    return schedule.draw(seed, n=per_scenario, span_s=spans, gap_s=gap_s, scenarios=tuple(stems))


def schedule_digest(entries) -> str:
    return hashlib.sha256(json.dumps([e.to_dict() for e in entries], sort_keys=True).encode()).hexdigest()[:16]


def parse_shard(text: str, what: str = "--shard") -> tuple[int, int]:
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise StudyInputError(f"{what} {text}: expected I/N with 0 <= I < N") from None
    if not (n >= 1 and 0 <= i < n):
        raise StudyInputError(f"{what} {text}: expected I/N with 0 <= I < N")
    return i, n


def shard_from(shard: str | None, shards: int | None, env=os.environ) -> tuple[int, int] | None:
    """The shard from `--shard`, else the scheduler's environment (as `aea sweep` reads it)."""
    if shard is not None:
        return parse_shard(shard)
    if env.get("SLURM_ARRAY_TASK_ID"):
        n = shards if shards is not None else env.get("SLURM_ARRAY_TASK_COUNT")
        if n is None:
            raise StudyInputError("SLURM_ARRAY_TASK_ID is set but not SLURM_ARRAY_TASK_COUNT: give --shards N")
        return parse_shard(f"{env['SLURM_ARRAY_TASK_ID']}/{n}", "SLURM_ARRAY_TASK_ID")
    if env.get("JOB_COMPLETION_INDEX"):
        if shards is None:
            raise StudyInputError("JOB_COMPLETION_INDEX is set: give --shards N (the Job's completions)")
        return parse_shard(f"{env['JOB_COMPLETION_INDEX']}/{shards}", "JOB_COMPLETION_INDEX")
    return None


# --- running a shard ------------------------------------------------------------------------

def _write_json(path: pathlib.Path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(obj, indent=1, default=str))
    os.replace(tmp, path)


def _mission_time(rig, t: float) -> float | None:
    st = rig.decoded("ADC_FlightState", t - 0.3, t + 0.05)
    return round(st[-1][1]["MissionTime"], 1) if st else None


def run_shard(entries, scenarios: dict[str, pathlib.Path], out: pathlib.Path, aea: str, tag: str,
              progress: bool = True) -> None:
    """Runs `entries` (one shard), one rig per scenario; writes DIR/cases/<id>.json and
    DIR/rigs/<scenario>-<tag>.json."""
    import logging

    from . import campaign, schedule
    from .faultrig import Rig

    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    campaign.ARTIFACTS = out / "failed_cases"
    log = (lambda m: print(f"aea_hil.fault_study: {m}", file=sys.stderr, flush=True)) if progress else (lambda m: None)
    for stem, path in scenarios.items():
        todo = [e for e in entries if e.scenario == stem and not (out / "cases" / f"{e.id}.json").exists()]
        if not todo:
            continue
        start, end = test_phase(path)
        last = max(todo, key=lambda e: e.start_s)
        until = min(end, start + last.start_s + last.duration_s + END_MARGIN_S)
        rig = Rig(aea, out / "rigs" / f"{stem}-{tag}", until_s=until, scenario=path, keep_s=120.0)
        log(f"{stem}: {len(todo)} faults on one real-time rig, until {until:g} s")
        rig.start()
        try:
            for e in sorted(todo, key=lambda e: e.start_s):
                rig.sleep_until(rig.t0 + e.start_s)
                t_a = time.time()
                res = campaign.run_case(rig, schedule.case_of(e))
                case_s = round(time.time() - t_a, 3)
                t_inj = rig.t0 + res.injected if res.injected is not None else rig.now()
                _write_json(out / "cases" / f"{e.id}.json",
                            {"entry": e.to_dict(), "result": res.__dict__, "mission_time_s": _mission_time(rig, t_inj),
                             "rig": f"{stem}-{tag}", "case_s": case_s})
                log(f"{e.id}: {'PASS' if res.passed else 'FAIL ' + '; '.join(res.errors)}")
        finally:
            rec = rig.stop()
        from .faultrig import candump_slice
        from .soak import recorder_failures

        for e in todo:  # the candump slice of each failing case (DIR/failed_cases/<id>.log)
            p = out / "cases" / f"{e.id}.json"
            r = json.loads(p.read_text())["result"] if p.exists() else None
            if r and not r["passed"] and r.get("injected") is not None:
                a = rig.t0 + r["injected"]
                candump_slice(rig.out / "can.log", a - 0.5, (r.get("end") or a + e.duration_s + 5.0) + 0.5,
                              out / "failed_cases" / f"{e.id}.log")

        _write_json(out / "rigs" / f"{stem}-{tag}.json",
                    {"scenario": stem, "recorder": rec, "failures": recorder_failures(rec),
                     "cases": [e.id for e in todo]})


# --- the report -----------------------------------------------------------------------------

def load_results(out: pathlib.Path) -> tuple[dict[str, dict], dict[str, dict]]:
    cases = {p.stem: json.loads(p.read_text()) for p in sorted((out / "cases").glob("*.json"))}
    rigs = {p.stem: json.loads(p.read_text()) for p in sorted((out / "rigs").glob("*.json"))}
    return cases, rigs


def _s(x) -> str:
    return "-" if x is None else f"{x:.3f}"


def junit(entries, cases: dict[str, dict], rigs: dict[str, dict], meta: dict) -> ET.ElementTree:
    """The JUnit XML of `entries`: one testcase each (failure: the criterion's message), a
    recorder suite with one testcase per rig."""
    root = ET.Element("testsuites", name="fault_study")
    by_scen: dict[str, list] = {}
    for e in entries:
        by_scen.setdefault(e.scenario, []).append(e)
    totals = {"tests": 0, "failures": 0, "errors": 0}
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime())
    for stem, es in by_scen.items():
        suite = ET.SubElement(root, "testsuite", name=f"fault_study.{stem}", timestamp=stamp, hostname=os.uname().nodename)
        props = ET.SubElement(suite, "properties")
        for key, val in meta.items():
            ET.SubElement(props, "property", name=key, value=str(val))
        n = {"tests": 0, "failures": 0, "errors": 0}
        t_sum = 0.0
        for e in es:
            n["tests"] += 1
            c = cases.get(e.id)
            tc = ET.SubElement(suite, "testcase", classname=f"fault_study.{stem}", name=e.id)
            desc = (f"{e.case}: {e.kind} on {e.target}, planned at {e.start_s:g} s for {e.duration_s:g} s")
            if c is None:
                n["errors"] += 1
                ET.SubElement(tc, "error", message="no result: the case did not run", type="not-run").text = desc
                tc.set("time", "0")
                continue
            r = c["result"]
            secs = float(c.get("case_s") or 0.0)
            t_sum += secs
            tc.set("time", f"{secs:.3f}")
            if not r["passed"]:
                n["failures"] += 1
                kind = "injection" if any(x.startswith("injection") for x in r["errors"]) else "criterion"
                f = ET.SubElement(tc, "failure", message=r["errors"][0] if r["errors"] else "failed", type=kind)
                f.text = "\n".join(r["errors"])
            out = [desc, f"injected at {_s(r.get('injected'))} s of the rig (mission time {c.get('mission_time_s')} s), "
                         f"detected at {_s(r.get('detected'))} s, recovered at {_s(r.get('recovered'))} s"]
            out += r.get("notes") or []
            ET.SubElement(tc, "system-out").text = "\n".join(out)
        for key, val in n.items():
            suite.set(key, str(val))
            totals[key] += val
        suite.set("skipped", "0")
        suite.set("time", f"{t_sum:.3f}")
    if rigs:
        suite = ET.SubElement(root, "testsuite", name="fault_study.recorder", timestamp=stamp)
        nf = 0
        for name, rg in rigs.items():
            tc = ET.SubElement(suite, "testcase", classname="fault_study.recorder", name=name, time="0")
            if rg["failures"]:
                nf += 1
                ET.SubElement(tc, "failure", message=rg["failures"][0], type="recorder").text = "\n".join(rg["failures"])
            rec = rg["recorder"]
            ET.SubElement(tc, "system-out").text = (
                f"hub carried {rec.get('hub_frames')} frames, recorded {rec.get('recorded')}, can.log "
                f"{rec.get('can_log_lines')} lines, tap drops {rec.get('tap_drops')}; exit {rec.get('codes')}")
        for key, val in (("tests", len(rigs)), ("failures", nf), ("errors", 0), ("skipped", 0)):
            suite.set(key, str(val))
        suite.set("time", "0")
        totals["tests"] += len(rigs)
        totals["failures"] += nf
    for key, val in totals.items():
        root.set(key, str(val))
    ET.indent(root)
    return ET.ElementTree(root)


COLUMNS = ["id", "scenario", "case", "kind", "target", "planned_s", "duration_s", "injected_s", "mission_time_s",
           "detect_ms", "recover_ms", "passed", "errors"]


def rows(entries, cases: dict[str, dict]) -> list[dict]:
    out = []
    for e in entries:
        c = cases.get(e.id)
        r = c["result"] if c else {}
        inj, det, rec, fend = (r.get(x) for x in ("injected", "detected", "recovered", "fault_end"))
        out.append({"id": e.id, "scenario": e.scenario, "case": e.case, "kind": e.kind, "target": e.target,
                    "planned_s": e.start_s, "duration_s": e.duration_s, "injected_s": "" if inj is None else round(inj, 3),
                    "mission_time_s": (c or {}).get("mission_time_s") if c else "",
                    "detect_ms": "" if inj is None or det is None else round(1000 * (det - inj)),
                    "recover_ms": "" if fend is None or rec is None else round(1000 * (rec - fend)),
                    "passed": "" if not c else ("PASS" if r["passed"] else "FAIL"),
                    "errors": "not run" if not c else "; ".join(r["errors"])})
    return out


def write_report(out: pathlib.Path, entries, meta: dict) -> dict:
    """DIR/junit.xml, DIR/results.csv, DIR/results.md of `entries` from DIR's results."""
    cases, rigs = load_results(out)
    tree = junit(entries, cases, rigs, meta)
    tree.write(out / "junit.xml", encoding="utf-8", xml_declaration=True)
    table = rows(entries, cases)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(table)
    root = tree.getroot()
    lines = [f"# Fault study: seed {meta.get('seed')}, {len(entries)} scheduled faults", "",
             f"JUnit: {root.get('tests')} tests, {root.get('failures')} failures, {root.get('errors')} errors "
             "(`junit.xml`). Times: planned s since the rig's test start; injected s of the rig's wall clock; "
             "mission time from ADC_FlightState.", "",
             "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in table:
        lines.append("| " + " | ".join(str(r[c]) for c in COLUMNS) + " |")
    lines.append("")
    for name, rg in rigs.items():
        rec = rg["recorder"]
        lines.append(f"- rig {name}: hub carried {rec.get('hub_frames')} frames, recorded {rec.get('recorded')}, "
                     f"can.log {rec.get('can_log_lines')} lines, tap drops {rec.get('tap_drops')}; "
                     + ("recorder PASS" if not rg["failures"] else "FAIL: " + "; ".join(rg["failures"])))
    (out / "results.md").write_text("\n".join(lines) + "\n")
    return {"tests": int(root.get("tests")), "failures": int(root.get("failures")), "errors": int(root.get("errors"))}


# --- the command line -----------------------------------------------------------------------

def _entries_from(obj: dict):
    from .schedule import Entry

    return [Entry(**e) for e in obj["entries"]]


def merge(dirs: list[pathlib.Path], out: pathlib.Path) -> dict:
    """Joins shard directories of one schedule (the same `schedule.json`) into `out`."""
    sched = None
    for d in dirs:
        try:
            s = json.loads((d / "schedule.json").read_text())
        except (OSError, ValueError) as e:
            raise StudyInputError(f"{d / 'schedule.json'}: {e}: expected a fault study's directory") from None
        if sched is not None and s["digest"] != sched["digest"]:
            raise StudyInputError(f"{d / 'schedule.json'}: digest {s['digest']}, expected {sched['digest']} "
                                  "(another schedule)")
        sched = s
    if sched is None:
        raise StudyInputError("merge: expected at least one directory")
    for d in dirs:
        if d.resolve() == out.resolve():
            continue
        for sub in ("cases", "rigs"):
            for p in (d / sub).glob("*.json"):
                (out / sub).mkdir(parents=True, exist_ok=True)
                shutil.copyfile(p, out / sub / p.name)
    out.mkdir(parents=True, exist_ok=True)
    merged = {**sched, "shard": None}
    _write_json(out / "schedule.json", merged)
    entries = _entries_from(sched)
    return write_report(out, entries, {k: merged[k] for k in ("seed", "per_scenario", "digest")})


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] == "merge":
            ap = argparse.ArgumentParser(prog="python -m aea_hil.fault_study merge")
            ap.add_argument("dirs", nargs="+")
            ap.add_argument("--out", required=True)
            a = ap.parse_args(argv[1:])
            r = merge([pathlib.Path(d) for d in a.dirs], pathlib.Path(a.out))
            print(f"aea_hil.fault_study: {r['tests']} tests, {r['failures']} failures, {r['errors']} errors -> "
                  f"{pathlib.Path(a.out) / 'junit.xml'}")
            return 0 if not (r["failures"] or r["errors"]) else 1
        return _study(argv)
    except StudyInputError as e:
        print(f"aea_hil.fault_study: error: {e}", file=sys.stderr)
        return 2


def _study(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m aea_hil.fault_study", description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="the study's directory (this shard's)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--per-scenario", type=int, default=12, help="faults per scenario (default 12)")
    ap.add_argument("--scenario", action="append", help="a scenario (repeat; default the shipped missions)")
    ap.add_argument("--gap-s", type=float, nargs=2, default=(3.0, 12.0), metavar=("LOW", "HIGH"),
                    help="the gap between one fault's recovery and the next fault, drawn in [LOW, HIGH] s")
    ap.add_argument("--shard", help="I/N: the entries whose index is I modulo N")
    ap.add_argument("--shards", type=int, help="N when the index comes from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX")
    ap.add_argument("--aea", help="the aea binary (default $AEA, else aea on the PATH)")
    ap.add_argument("--list", action="store_true", help="print this shard's entry ids, one a line, and stop")
    a = ap.parse_args(argv)
    if a.per_scenario < 1:
        raise StudyInputError(f"--per-scenario {a.per_scenario}: expected at least 1")
    if not 0 <= a.gap_s[0] <= a.gap_s[1]:
        raise StudyInputError(f"--gap-s {a.gap_s[0]} {a.gap_s[1]}: expected 0 <= LOW <= HIGH")
    scen = [pathlib.Path(s) for s in (a.scenario or SHIPPED)]
    for p in scen:
        if not p.is_file():
            raise StudyInputError(f"--scenario {p}: no such file")
    entries = plan(scen, a.seed, a.per_scenario, tuple(a.gap_s))
    sh = shard_from(a.shard, a.shards)
    mine = entries if sh is None else [e for e in entries if e.index % sh[1] == sh[0]]
    if a.list:
        print("\n".join(e.id for e in mine))
        return 0
    if not a.out:
        raise StudyInputError("--out: expected the study's directory")
    from . import aea_binary

    try:
        aea = a.aea or aea_binary()
    except FileNotFoundError as e:
        raise StudyInputError(str(e)) from None
    if not pathlib.Path(aea).is_file():
        raise StudyInputError(f"--aea {aea}: no such file")
    out = pathlib.Path(a.out).resolve()
    digest = schedule_digest(entries)
    meta = {"seed": a.seed, "per_scenario": a.per_scenario, "digest": digest,
            "shard": "all" if sh is None else f"{sh[0]}/{sh[1]}"}
    prev = out / "schedule.json"
    if prev.exists():
        old = json.loads(prev.read_text())
        if old.get("digest") != digest:
            raise StudyInputError(f"{prev}: another schedule (digest {old.get('digest')}, this one {digest}): "
                                  "expected a new directory or the same options")
    _write_json(prev, {**meta, "scenarios": [str(p.resolve()) for p in scen], "gap_s": list(a.gap_s),
                       "entries": [e.to_dict() for e in entries]})
    tag = "all" if sh is None else f"shard{sh[0]}of{sh[1]}"
    run_shard(mine, {p.stem: p.resolve() for p in scen}, out, aea, tag)
    r = write_report(out, mine, meta)
    print(f"aea_hil.fault_study: {r['tests']} tests, {r['failures']} failures, {r['errors']} errors -> {out / 'junit.xml'}")
    return 0 if not (r["failures"] or r["errors"]) else 1


if __name__ == "__main__":
    sys.exit(main())
