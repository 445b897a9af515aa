"""Run / trial bookkeeping of the stability monitor over FootPressureSeries messages (no rclpy).

The simulator publishes one ``gait_interfaces/FootPressureSeries`` per completed run on
``<ns>/foot_pressure_series`` (FootPressureSeries.msg states the protocol):

- a run message (``repetition >= 0``) carries the run's whole candidate-phase series: ``stamps``
  (s since the run start), ``phase`` (uint8 per sample), the four sole forces [N], and
  ``fell`` / ``fall_time`` / ``fall_reason`` / ``n_cycles`` from the trial runner's RunOutcome;
- ``last_in_trial`` marks the trial's last message; ``runs_in_trial`` is the number of runs the
  trial has. A trial that ends early is closed by a message with ``repetition == -1`` and
  ``runs_in_trial`` = the runs completed.

The node converts each message to a :class:`RunSeries` and feeds it, per worker namespace, to a
:class:`TrialBook`, which returns the verdict events to publish (the run verdict, and the trial
verdict when the message closes the trial). Verdicts use the same pure functions as the offline
path (``regularity.run_verdict`` / ``trial_verdict``) on the same numbers, so the graph and the
offline evaluation agree exactly.

Malformed series (our choices):
- ``series_problem`` names what is wrong (NaN / inf, arrays of different lengths, stamps not
  increasing, unknown phase, repetition out of range). Such a run is refused: its pressures are
  not judged, the reason is logged by the node, and the run counts as UNSTABLE in its trial
  (verdict reason ``series refused: ...``), so the trial still gets its verdict and nobody waits
  for one that never comes. A series without ``trial_id`` or with ``repetition < -1`` cannot be
  attributed to a trial and is dropped (``TrialBook.feed`` raises ``ValueError``; logged).
- A run announced by ``runs_in_trial`` whose series never arrived counts as unstable
  ("no series received").
- Messages of a trial already closed are ignored (duplicates, a replayed bag of an old trial).
"""
from __future__ import annotations

import collections
import dataclasses
import math
from typing import Optional, Union

import numpy as np

from stability_monitor_node.regularity import (DEFAULT_CYCLES, DEFAULT_THRESHOLD, RunVerdict,
                                               TrialVerdict, run_verdict, trial_verdict)

#: FootPressureSeries.PHASE_* (the same numbers as FootPressure.PHASE_*).
PHASE_IDLE, PHASE_BLEND_IN, PHASE_CANDIDATE, PHASE_BLEND_OUT = 0, 1, 2, 3


@dataclasses.dataclass
class RunSeries:
    """One FootPressureSeries message as arrays.

    Attributes:
        trial_id: the trial; repetition: 0-based run index, -1 = trial close without a run.
        runs_in_trial: runs of the trial; last_in_trial: this message closes the trial.
        stamps: (N,) s since the run start; phase: (N,) int (PHASE_*).
        pressures: (N, 4) newtons, columns LF, LB, RF, RB (``regularity.SENSORS``).
        fell, fall_time (s since run start, NaN if not), fall_reason, n_cycles: the run's outcome.
        stamp: s, simulated time of the message (header stamp).
    """
    trial_id: str
    repetition: int
    runs_in_trial: int
    last_in_trial: bool
    stamps: np.ndarray
    phase: np.ndarray
    pressures: np.ndarray
    fell: bool = False
    fall_time: float = math.nan
    fall_reason: str = ""
    n_cycles: int = 0
    stamp: float = math.nan


def series_from_columns(trial_id: str, repetition: int, runs_in_trial: int, last_in_trial: bool,
                        stamps, phase, columns, **outcome) -> tuple[RunSeries, Optional[str]]:
    """Build a RunSeries from per-sample columns of possibly different lengths.

    Args:
        stamps: (N,) s; phase: (N,); columns: four sequences (LF, LB, RF, RB) [N] each.
        outcome: ``fell``, ``fall_time``, ``fall_reason``, ``n_cycles``, ``stamp``.
    Returns:
        (series, problem): ``problem`` is None, or why the columns do not form a series
        (different lengths); then ``pressures`` is empty (0, 4).
    """
    t = np.asarray(stamps, dtype=float).reshape(-1)
    ph = np.asarray(phase, dtype=np.int64).reshape(-1)
    cols = [np.asarray(c, dtype=float).reshape(-1) for c in columns]
    lengths = {"stamps": len(t), "phase": len(ph),
               **{name: len(c) for name, c in zip(("left_front", "left_back", "right_front", "right_back"), cols)}}
    problem = None
    if len(set(lengths.values())) != 1:
        problem = "arrays of different lengths: " + ", ".join(f"{k} {v}" for k, v in lengths.items())
        pressures = np.zeros((0, 4))
    else:
        pressures = np.column_stack(cols) if len(t) else np.zeros((0, 4))
    s = RunSeries(trial_id=str(trial_id), repetition=int(repetition), runs_in_trial=int(runs_in_trial),
                  last_in_trial=bool(last_in_trial), stamps=t, phase=ph, pressures=pressures, **outcome)
    return s, problem


def series_problem(s: RunSeries) -> Optional[str]:
    """Why ``s`` cannot be judged, or None if it is well formed (see the module docstring)."""
    n = len(s.stamps)
    if len(s.phase) != n or s.pressures.shape != (n, 4):
        return (f"arrays of different lengths: {n} stamps, {len(s.phase)} phases, "
                f"pressures {s.pressures.shape}")
    if s.repetition >= 0 and s.repetition >= s.runs_in_trial:
        return f"repetition {s.repetition} >= runs_in_trial {s.runs_in_trial}"
    if s.repetition == -1 and n:
        return f"a trial close (repetition -1) must carry no samples, got {n}"
    if not np.all(np.isfinite(s.stamps)):
        return "non-finite stamps"
    if n > 1 and np.any(np.diff(s.stamps) <= 0):
        return "stamps not increasing"
    if not np.all(np.isfinite(s.pressures)):
        bad = int(np.count_nonzero(~np.isfinite(s.pressures)))
        return f"{bad} non-finite foot pressure value(s) (NaN/inf)"
    if n and (s.phase.min() < PHASE_IDLE or s.phase.max() > PHASE_BLEND_OUT):
        return f"unknown phase value(s) {sorted(set(s.phase.tolist()) - {0, 1, 2, 3})}"
    return None


def candidate_pressures(s: RunSeries) -> np.ndarray:
    """The judged samples of a well-formed series: rows with phase == PHASE_CANDIDATE, (M, 4) N."""
    return s.pressures[s.phase == PHASE_CANDIDATE]


@dataclasses.dataclass
class VerdictEvent:
    """A verdict to publish. ``repetition`` is the run index, or -1 for the trial verdict;
    ``stamp`` [s] is the simulated time of the message that completed it."""
    trial_id: str
    repetition: int
    verdict: Union[RunVerdict, TrialVerdict]
    stamp: float
    runs: int
    falls: int


class TrialBook:
    """Collect the run verdicts of one worker's trials and emit run and trial verdicts.

    Args:
        n_cycles: Eq. 2's n for series that carry ``n_cycles == 0`` (gait_sim_node always
            fills it in: the candidate cycles executed, as the offline path uses).
        threshold: g; may be changed between messages via the attribute.
        remember_closed: how many closed trial ids to remember (late duplicates are ignored).
    """

    def __init__(self, n_cycles: int = DEFAULT_CYCLES, threshold: float = DEFAULT_THRESHOLD,
                 remember_closed: int = 1000):
        self.n_cycles = int(n_cycles)
        self.threshold = float(threshold)
        self._closed: collections.deque = collections.deque(maxlen=remember_closed)
        self._open: dict[str, dict[int, RunVerdict]] = {}

    def judge(self, s: RunSeries, problem: Optional[str] = None) -> RunVerdict:
        """The run verdict of run message ``s`` (``problem``: why it is refused, or None)."""
        problem = problem or series_problem(s)
        if problem:
            return RunVerdict(np.full(4, np.nan), math.nan, False, f"series refused: {problem}",
                              fell=bool(s.fell), threshold=self.threshold)
        n = int(s.n_cycles) if s.n_cycles > 0 else self.n_cycles
        return run_verdict(candidate_pressures(s), n, self.threshold, fell=bool(s.fell),
                           fall_reason=str(s.fall_reason))

    def feed(self, s: RunSeries, problem: Optional[str] = None) -> list[VerdictEvent]:
        """Consume one message; return the verdicts it completes (0, 1 or 2 events).

        ``problem`` (e.g. from ``series_from_columns``) refuses the run as ``series_problem``
        would. Raises ``ValueError`` for a message that belongs to no trial (empty trial_id,
        repetition < -1); nothing is recorded then.
        """
        if not s.trial_id:
            raise ValueError("series without trial_id")
        if s.repetition < -1:
            raise ValueError(f"repetition {s.repetition} < -1")
        if s.trial_id in self._closed:
            return []
        runs = self._open.setdefault(s.trial_id, {})
        events: list[VerdictEvent] = []
        if s.repetition >= 0 and s.repetition not in runs:
            v = self.judge(s, problem)
            runs[s.repetition] = v
            events.append(VerdictEvent(s.trial_id, s.repetition, v, s.stamp, 1, int(v.fell)))
        if s.last_in_trial:
            events.append(self._close(s.trial_id, max(0, int(s.runs_in_trial)), s.stamp))
        return events

    def _close(self, trial_id: str, n_runs: int, stamp: float) -> VerdictEvent:
        runs = self._open.pop(trial_id, {})
        verdicts = [runs.get(k) or RunVerdict(np.full(4, np.nan), math.nan, False,
                                              "no series received for this run", threshold=self.threshold)
                    for k in range(n_runs)]
        tv = trial_verdict(verdicts, self.threshold)
        self._closed.append(trial_id)
        return VerdictEvent(trial_id, -1, tv, stamp, tv.runs, tv.falls)

    @property
    def open_trials(self) -> list[str]:
        """Trials with runs judged but not yet closed."""
        return list(self._open)
