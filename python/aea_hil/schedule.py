"""Seeded random fault schedules drawn from the fault campaign's cases (`aea_hil.campaign`):
each entry is one of the campaign's bus or plant faults (its TEST_FaultCmd kind and target,
judged by that case's criteria), a start and a duration drawn from a seeded generator.
The soak (`aea_hil.soak`) and the fault study (`aea_hil.fault_study`) draw from here.

    >>> from aea_hil import schedule
    >>> a = schedule.draw(seed=7, n=3, gap_s=(10.0, 20.0))
    >>> a == schedule.draw(seed=7, n=3, gap_s=(10.0, 20.0))
    True
    >>> [e.index for e in a], a[0].start_s < a[1].start_s < a[2].start_s
    ([0, 1, 2], True)

The pool is every case of `campaign.CASES_A` whose injection is a TEST_FaultCmd
(`campaign.fiu`, carrying its `FaultSpec`): a fault the hub's or the plant's fault-insertion
unit applies and lifts at its expiry, leaving the rig as it was, so it is safe to repeat.
Left out: the spoofed and hostile traffic of the test equipment (not a TEST_FaultCmd: its own
pacing, no expiry), the node faults of `CASES_B` (they kill or freeze processes: a soak of
the processes' memory and handles restarts none), and `EXCLUDED` below.
"""

from __future__ import annotations

import dataclasses
import random
from dataclasses import dataclass

from . import campaign
from .campaign import Case

# Cases of CASES_A with a TEST_FaultCmd that a random schedule does not draw, and why.
EXCLUDED = {
    "sensor_noise_ips_parting": "waits for the parting strips to draw (icing only): a random start may meet none",
}

# Cases whose fault keeps the campaign's duration (the others are drawn in [1, STRETCH_MAX]
# times theirs: their criteria are judged from the fault's end and hold for any length).
FIXED_DURATION = {
    "babbling_0x000_full": "the bus is starved for the whole fault: its ack (timeout 2.5 s) comes after it",
    "gen_fail_0s5": "a blackout: the campaign's criteria are for the GCU's 0.5 s re-excitation",
    "sspc_stuck_open_fcs": "an essential load cut in the engine: the campaign's 0.5 s",
}
STRETCH_MAX = 2.0
# The campaign's injection itself, the recovery wait and the verdict, beyond the fault: s.
CASE_OVERHEAD_S = 1.0


@dataclass(frozen=True)
class Entry:
    """One scheduled fault."""

    index: int  # position in the schedule (the order shards count)
    id: str  # stable: scenario, index and case
    scenario: str  # the mission's scenario stem ("" in a soak: its own scenario)
    case: str  # the campaign case it is drawn from
    kind: str  # FaultKind name
    target: str  # the frames or the plant target hit
    start_s: float  # planned start, s since the rig's test start
    duration_s: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def pool(cases: list[Case] | None = None) -> list[Case]:
    """The cases a schedule draws from, in the campaign's order."""
    cases = campaign.CASES_A if cases is None else cases
    return [c for c in cases if getattr(c.inject, "spec", None) is not None and c.name not in EXCLUDED]


def by_name(name: str) -> Case:
    for c in campaign.CASES_A:
        if c.name == name:
            return c
    raise KeyError(f"no campaign case {name!r}")


def stretched(case: Case, duration_s: float) -> Case:
    """`case` with its TEST_FaultCmd lasting `duration_s` (the case itself at its own)."""
    spec = case.inject.spec
    if abs(duration_s - spec.duration_s) < 1e-9:
        return case
    inject = campaign.fiu(spec.kind, spec.msg, spec.target, spec.param, duration_s, applier=spec.applier,
                          status=spec.status, ack_timeout=spec.ack_timeout)
    return dataclasses.replace(case, inject=inject, what=f"{case.what} [scheduled for {duration_s:g} s]")


def case_of(entry: Entry) -> Case:
    """The campaign case an entry runs: its case, for its drawn duration."""
    return stretched(by_name(entry.case), entry.duration_s)


def draw(seed: int, n: int | None = None, span_s: float | dict[str, float] | None = None,
         gap_s: tuple[float, float] = (10.0, 50.0),
         first_s: float = 5.0, scenarios: tuple[str, ...] = ("",), cases: list[Case] | None = None) -> list[Entry]:
    """A schedule of `n` faults (or as many as start before `span_s`: one figure, or one per
    scenario), per scenario in `scenarios` (each its own sequence from `first_s`, the
    entries of all of them in one index order): case drawn uniformly from `pool(cases)`, duration uniformly in [1,
    STRETCH_MAX] times the case's own (0.1 s steps; FIXED_DURATION cases keep theirs), the
    next start after this fault's end, the case's recovery time and a gap drawn uniformly
    in `gap_s`. The same arguments give the same schedule."""
    if n is None and span_s is None:
        raise ValueError("draw: give n or span_s")
    if gap_s[0] < 0 or gap_s[1] < gap_s[0]:
        raise ValueError(f"draw: gap_s {gap_s}: expected 0 <= low <= high")
    rng = random.Random(seed)
    choices = pool(cases)
    if not choices:
        raise ValueError("draw: no case to draw from")
    out: list[Entry] = []
    for scen in scenarios:
        t = first_s
        count = 0
        span = span_s.get(scen) if isinstance(span_s, dict) else span_s
        while (n is None or count < n) and (span is None or t < span):
            case = rng.choice(choices)
            spec = case.inject.spec
            if case.name in FIXED_DURATION:
                d = spec.duration_s
            else:
                d = round(rng.uniform(1.0, STRETCH_MAX) * spec.duration_s, 1)
            idx = len(out)
            tag = f"{scen}-" if scen else ""
            out.append(Entry(idx, f"{tag}{idx:04d}-{case.name}", scen, case.name, spec.kind.name,
                             spec.target_name(), round(t, 3), d))
            count += 1
            t += d + case.recovery_s + CASE_OVERHEAD_S + rng.uniform(*gap_s)
    return out


def shard(entries: list[Entry], i: int, n: int) -> list[Entry]:
    """Shard `i` of `n`: the entries whose index is `i` modulo `n` (as `aea sweep --shard`)."""
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(f"shard {i}/{n}: expected I/N with 0 <= I < N")
    return [e for e in entries if e.index % n == i]
