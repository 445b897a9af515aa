"""Run / trial bookkeeping of the stability monitor over one /foot_pressure stream (no rclpy).

The monitor node feeds every FootPressure sample of one simulator worker, in arrival order,
to a ``TrialTracker`` and publishes the verdict events it returns. The stream protocol (the
simulator node follows it; FootPressure.msg states it too):

- Every sample carries ``trial_id`` (the ExecuteGait trial), ``repetition`` (0-based run
  index), ``phase`` (0 idle, 1 blend in, 2 candidate = the executed cycles, 3 blend out) and the
  four sole forces (N). Samples with ``trial_id == ""`` (standing by between trials) are ignored.
- ``run_end = true`` on the last sample of every COMPLETED run (the run ``repetition``);
  ``fell = true`` as well when that run was aborted because the robot fell. The run is judged
  then, from its phase-2 samples (``regularity.run_verdict``), and one run event is emitted.
  The run_end sample itself is a marker: its forces are not judged (gait_sim_node repeats the
  run's last control sample in it).
- A sample with ``phase == PHASE_IDLE`` and ``run_end = true`` closes the trial ``trial_id``;
  its ``repetition`` holds the number of runs the trial had. The trial event is emitted then
  (``regularity.trial_verdict``). A run interrupted by a cancel has no ``run_end`` and is not
  counted in that number: an open run with ``repetition >= number`` is dropped without verdict.

Robustness against lost samples (the topic is best effort), our choices:
- A sample of another trial_id while a trial is open closes the open trial first (its close
  sample was lost); a sample of a new repetition while a run is open finishes that run as
  unstable ("run end not received"), since a lost ``run_end`` may have carried ``fell``.
- Runs announced by the close sample but never seen count as unstable ("no samples").
- Candidate-phase samples are resampled onto a uniform time grid when the header stamps show
  gaps (> 1.5 sample periods), so a few lost samples do not masquerade as irregularity; the
  run's reason then says how many were missing.
- Samples of a trial already closed are ignored (late or duplicate).
- ``mark_diverged`` (non-finite joint states, see the node) makes the open run count as fallen.
"""
from __future__ import annotations

import collections
import dataclasses
import math
from typing import Optional, Union

import numpy as np

from stability_monitor_node.regularity import (DEFAULT_CYCLES, DEFAULT_THRESHOLD, RunVerdict,
                                               TrialVerdict, run_verdict, trial_verdict)

PHASE_IDLE, PHASE_BLEND_IN, PHASE_CANDIDATE, PHASE_BLEND_OUT = 0, 1, 2, 3


@dataclasses.dataclass
class PressureSample:
    """One FootPressure message as plain data. ``pressures``: (4,) N, LF LB RF RB; ``stamp``: s."""
    trial_id: str
    repetition: int
    phase: int
    pressures: np.ndarray
    stamp: float = math.nan
    run_end: bool = False
    fell: bool = False


@dataclasses.dataclass
class VerdictEvent:
    """A verdict to publish. ``repetition`` is the run index, or -1 for the trial verdict."""
    trial_id: str
    repetition: int
    verdict: Union[RunVerdict, TrialVerdict]
    stamp: float
    runs: int
    falls: int


@dataclasses.dataclass
class _Run:
    repetition: int
    stamps: list = dataclasses.field(default_factory=list)
    rows: list = dataclasses.field(default_factory=list)
    diverged: str = ""
    last_phase: int = PHASE_IDLE


def resample_uniform(stamps, rows) -> tuple[np.ndarray, int]:
    """Fill gaps in a sampled signal by linear interpolation onto the nominal sample grid.

    Args:
        stamps: (N,) seconds, increasing; rows: (N, 4) values.
    Returns:
        (rows on the uniform grid (M, 4), number of samples that were missing = M - N).
        Without usable stamps (NaN, non-increasing, < 3 samples) the rows come back unchanged.
    """
    t = np.asarray(stamps, dtype=float).reshape(-1)
    x = np.asarray(rows, dtype=float)
    if len(t) < 3 or x.ndim != 2 or x.shape[0] != len(t) or not np.all(np.isfinite(t)):
        return x, 0
    dt = np.diff(t)
    if np.any(dt <= 0):
        return x, 0
    period = float(np.median(dt))
    if not np.any(dt > 1.5 * period):
        return x, 0
    m = int(round((t[-1] - t[0]) / period)) + 1
    grid = t[0] + period * np.arange(m)
    out = np.column_stack([np.interp(grid, t, x[:, k]) for k in range(x.shape[1])])
    return out, m - len(t)


class TrialTracker:
    """Assemble runs and trials from one sample stream and judge them.

    Args:
        n_cycles: gait cycles in the candidate phase (5).
        threshold: g (0.5); may be changed between runs via the attribute.
        remember_closed: how many closed trial ids to remember (late samples are ignored).
    """

    def __init__(self, n_cycles: int = DEFAULT_CYCLES, threshold: float = DEFAULT_THRESHOLD,
                 remember_closed: int = 1000):
        self.n_cycles = int(n_cycles)
        self.threshold = float(threshold)
        self._closed = collections.deque(maxlen=remember_closed)
        self._closed_set: set = set()
        self.trial_id: Optional[str] = None
        self._runs: dict[int, RunVerdict] = {}
        self._run: Optional[_Run] = None

    # ---- public ---------------------------------------------------------------------
    def mark_diverged(self, reason: str) -> None:
        """Count the open run (if any) as fallen, e.g. after a non-finite joint state."""
        if self._run is not None and not self._run.diverged:
            self._run.diverged = reason

    def feed(self, s: PressureSample) -> list[VerdictEvent]:
        """Consume one sample; return the verdicts it completes (0, 1 or 2 events)."""
        events: list[VerdictEvent] = []
        if not s.trial_id or s.trial_id in self._closed_set:
            return events
        if self.trial_id is not None and s.trial_id != self.trial_id:
            events += self._close_trial(expected=None, stamp=s.stamp)
        if self.trial_id is None:
            self.trial_id = s.trial_id
            self._runs = {}
            self._run = None
        if s.phase == PHASE_IDLE and s.run_end:
            events += self._close_trial(expected=int(s.repetition), stamp=s.stamp)
            return events
        rep = int(s.repetition)
        if rep in self._runs:
            return events  # a finished run's late sample
        if self._run is not None and self._run.repetition != rep:
            events.append(self._finish_lost(s.stamp))
        if self._run is None:
            self._run = _Run(rep)
        run = self._run
        run.last_phase = int(s.phase)
        if s.run_end:
            # The run_end sample is a marker (gait_sim_node repeats the run's last control
            # sample in it); its forces are not judged, so they are never counted twice.
            events.append(self._finish(run, fell=bool(s.fell), stamp=s.stamp))
        elif s.phase == PHASE_CANDIDATE:
            run.stamps.append(float(s.stamp))
            run.rows.append(np.asarray(s.pressures, dtype=float).reshape(4))
        return events

    def flush(self, stamp: float = math.nan) -> list[VerdictEvent]:
        """Close the open trial now (e.g. at shutdown), judging what was received."""
        if self.trial_id is None:
            return []
        return self._close_trial(expected=None, stamp=stamp)

    # ---- internals ------------------------------------------------------------------
    def _finish(self, run: _Run, fell: bool, stamp: float) -> VerdictEvent:
        phase_names = {0: "idle", 1: "blend-in", 2: "candidate", 3: "blend-out"}
        if fell or run.diverged:
            why = run.diverged or (f"simulator reported a fall during the "
                                   f"{phase_names.get(run.last_phase, '?')} phase")
            v = run_verdict(np.zeros((0, 4)), self.n_cycles, self.threshold, fell=True, fall_reason=why)
        else:
            rows = np.array(run.rows).reshape(-1, 4)
            rows, missing = resample_uniform(run.stamps, rows)
            v = run_verdict(rows, self.n_cycles, self.threshold)
            if missing:
                v.reason += f" ({missing} lost samples interpolated)"
        self._runs[run.repetition] = v
        self._run = None
        return VerdictEvent(self.trial_id, run.repetition, v, stamp, 1, int(v.fell))

    def _finish_lost(self, stamp: float) -> VerdictEvent:
        run = self._run
        v = RunVerdict(np.full(4, np.nan), math.nan, False,
                       "run end not received (samples lost); counted unstable",
                       threshold=self.threshold)
        self._runs[run.repetition] = v
        self._run = None
        return VerdictEvent(self.trial_id, run.repetition, v, stamp, 1, 0)

    def _close_trial(self, expected: Optional[int], stamp: float) -> list[VerdictEvent]:
        events = []
        if self._run is not None:
            if expected is not None and self._run.repetition >= expected:
                # Interrupted (cancelled) run: the close sample does not count it, so neither
                # do we; it gets no verdict.
                self._run = None
            else:
                events.append(self._finish_lost(stamp))
        n = max([expected or 0] + [k + 1 for k in self._runs])
        runs = []
        for k in range(n):
            if k in self._runs:
                runs.append(self._runs[k])
            else:
                runs.append(RunVerdict(np.full(4, np.nan), math.nan, False,
                                       "no samples of this run received", threshold=self.threshold))
        tv = trial_verdict(runs, self.threshold)
        if expected is None and n > 0:
            tv.reason += " (trial close sample not received)"
        events.append(VerdictEvent(self.trial_id, -1, tv, stamp, tv.runs, tv.falls))
        self._closed.append(self.trial_id)
        self._closed_set = set(self._closed)
        self.trial_id = None
        self._runs = {}
        self._run = None
        return events
