"""Stability evaluation without ROS, for the offline experiment and benchmarks.

The same judgement as the graph: the simulator's trial runner executes a candidate
``repetitions`` times with seeded noise (gait_sim_node.trial), and the stability monitor's
verdict functions (stability_monitor_node.regularity) judge the runs. Candidates are spread
over ``workers`` processes (MuJoCo and the verdicts are CPU-bound; processes sidestep the GIL).
"""
from __future__ import annotations

import multiprocessing as mp


from gait_optimizer_node.goals import DEFAULT_REPETITIONS
from gait_optimizer_node.problem import Evaluation, GaitProblem
from gait_sim_node.sim_params import DEFAULT_NOISE_SCALE
from stability_monitor_node.regularity import DEFAULT_THRESHOLD

# One trial runner per worker process, built by the pool initializer (a process-local cache,
# not shared state: each process owns its MuJoCo model and data).
_PROCESS_RUNNER = None


def make_runner(initial_gait=None, noise_scale: float = 1.0, stabilizer: str = "none"):
    """A TrialRunner on the default model with the given initial gait (default: the CPG gait) and
    stabiliser (``gait_sim_node.trial.STABILIZERS``)."""
    from gait_sim_node import trial
    from gait_sim_node.gait import cpg_gait
    gait = initial_gait if initial_gait is not None else cpg_gait()
    from gait_sim_node.trial import scaled_noise
    noise = scaled_noise(noise_scale)
    return trial.TrialRunner(initial_gait=gait, noise=noise, timing=trial.TrialTiming.for_gait(gait),
                             stabilizer=trial.stabilizer_config(stabilizer))


def _init_process(initial_gait, noise_scale, stabilizer):
    global _PROCESS_RUNNER
    _PROCESS_RUNNER = make_runner(initial_gait, noise_scale, stabilizer)


def judge(runner, candidate_gait, repetitions: int, seed: int, threshold: float,
          outcomes: list | None = None) -> Evaluation:
    """Execute ``candidate_gait`` (a gait_sim_node Gait) and judge it as the monitor would.
    ``outcomes``, if given, receives the runs' ``RunOutcome`` objects."""
    from stability_monitor_node.regularity import run_verdict, trial_verdict
    # Run k with seed + k, one run per call: the noise the sim node draws for an ExecuteGait
    # goal with use_seed (gait_sim_node.sim_node), so both paths judge identical runs.
    runs = [o for k in range(repetitions)
            for o in runner.run(candidate_gait, repetitions=1, seed=(seed + k) % 2**32)]
    if outcomes is not None:
        outcomes.extend(runs)
    verdicts = [run_verdict(o.pressures, o.n_cycles, threshold=threshold, fell=o.fell, fall_reason=o.fall_reason)
                for o in runs]
    tv = trial_verdict(verdicts)
    return Evaluation(bool(tv.stable), str(tv.reason), sum(o.fell for o in runs),
                      float(tv.min_regularity), [float(o.lateral_swing) for o in runs],
                      [float(o.forward_distance) for o in runs])


def _judge_in_process(args):
    gait, repetitions, seed, threshold = args
    return judge(_PROCESS_RUNNER, gait, repetitions, seed, threshold)


class Evaluator:
    """What the offline and the graph evaluator share: ``evaluator(list of alpha (G,)) ->
    list[bool]`` (:meth:`evaluate_full`'s verdicts), ``reset(seed)`` for a restart, every
    evaluation kept in ``history``, and ``with`` closing it (``close(terminate=...)``)."""

    def __init__(self, problem: GaitProblem, initial_gait, repetitions: int, threshold: float, seed: int):
        self.problem = problem
        self.initial_gait = initial_gait
        self.repetitions = int(repetitions)
        self.threshold = float(threshold)
        self.seed = int(seed)
        self.count = 0                  # evaluations since the last reset (they pick the seeds)
        self.history: list[Evaluation] = []

    def reset(self, seed: int) -> None:
        """Start a new, independent sequence of evaluations (a restart) on the same workers."""
        self.seed = int(seed)
        self.count = 0
        self.history = []

    def evaluate_full(self, alphas, repetitions: int | None = None) -> list[Evaluation]:
        raise NotImplementedError

    def close(self, terminate: bool = False) -> None:
        raise NotImplementedError

    def __call__(self, alphas) -> list[bool]:
        return [e.stable for e in self.evaluate_full(alphas)]

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.close(terminate=exc_type is not None)


class LocalEvaluator(Evaluator):
    """``evaluate(list of alpha (G,)) -> list[bool]`` on a process pool; keeps every evaluation."""

    def __init__(self, problem: GaitProblem, initial_gait, repetitions: int = DEFAULT_REPETITIONS,
                 threshold: float = DEFAULT_THRESHOLD, workers: int = 1, noise_scale: float = DEFAULT_NOISE_SCALE,
                 seed: int = 0, stabilizer: str = "none"):
        super().__init__(problem, initial_gait, repetitions, threshold, seed)
        self._workers = max(1, int(workers))
        if self._workers > 1:
            from gait_sim_node.spin import children_ignore_sigint
            with children_ignore_sigint():      # the workers leave a terminal's Ctrl-C to this process
                self._pool = mp.get_context("spawn").Pool(self._workers, initializer=_init_process,
                                                          initargs=(initial_gait, noise_scale, stabilizer))
            self._runner = None
        else:
            self._pool = None
            self._runner = make_runner(initial_gait, noise_scale, stabilizer)

    def candidate_gait(self, alpha):
        from dataclasses import replace
        return replace(self.initial_gait, positions=self.problem.gait(alpha), source="candidate")

    def evaluate_full(self, alphas, repetitions: int | None = None) -> list[Evaluation]:
        """Judge each alpha (G,) with ``repetitions`` runs (default: the evaluator's)."""
        from gait_optimizer_node.run import seed_of
        reps = self.repetitions if repetitions is None else int(repetitions)
        jobs = []
        for a in alphas:
            jobs.append((self.candidate_gait(a), reps, seed_of(self.seed, self.count, reps), self.threshold))
            self.count += 1
        if self._pool is not None:
            out = self._pool.map(_judge_in_process, jobs)
        else:
            out = [judge(self._runner, *job) for job in jobs]
        self.history.extend(out)
        return out

    def close(self, terminate: bool = False):
        """End the pool: wait for it, or (``terminate``, after an error or a Ctrl-C) stop its
        workers at once instead of waiting for the runs they are in."""
        if self._pool is not None:
            if terminate:
                self._pool.terminate()
            else:
                self._pool.close()
            self._pool.join()
            self._pool = None
