"""One OptimizeGait goal, executed by the optimizer node (see optimizer_node.py).

The node provides ``wait_references``, ``wait_for_workers``, ``evaluate_gaits`` (raising
``optimizers.OptimizationCancelled`` when the goal is cancelled or the node stops: the one
exception for that event), ``should_stop``, ``publish_progress``, ``worker_count``, ``pool``
(``worker_pool.WorkerPool``: its incidents and per-worker trial counts go into the result
message and ``summary.txt``) and the recording calls.
"""
from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from gait_interfaces.action import OptimizeGait
from gait_interfaces.msg import OptimizationProgress
from gait_optimizer_node.conversions import arrays_to_trajectory, problem_from_trajectories
from gait_optimizer_node.goals import resolve_goal
from gait_optimizer_node.optimizers import make_optimizer
from gait_optimizer_node.problem import Evaluation
from gait_optimizer_node.verification import VERIFY_RUNS, verified_best


def seed_of(goal_seed: int, evaluation_index: int, repetitions: int) -> int:
    """Noise seed of run 0 of the k-th stability evaluation: disjoint per evaluation, reproducible."""
    return (int(goal_seed) * 1_000_003 + evaluation_index * repetitions) % 2**32


class OptimizationRun:
    def __init__(self, node, goal_handle):
        self.node = node
        self.goal_handle = goal_handle
        self.goal = resolve_goal(goal_handle.request)
        self.history = []
        self.evaluations = []  # Evaluation per stability evaluation, in order
        self._eval_count = 0
        self.max_workers = int(getattr(goal_handle.request, "max_workers", 0))   # 0 = every worker
        self.workers = 1              # candidates per batch: the usable workers (see execute)
        self._incidents0 = len(node.pool.incidents)
        self._trials0 = {ns: w.trials for ns, w in node.pool.workers.items()}

    def _batch_size(self) -> int:
        """Candidates hill climbing hands over at once: the workers usable now (capped by the
        goal's ``max_workers``), so a worker that joins mid-run gets work from the next batch."""
        n = max(1, self.node.worker_count)
        return min(n, self.max_workers) if self.max_workers > 0 else n

    # stability of a batch of alpha vectors (G,) on the sim pool
    def _evaluate_alphas(self, alphas, tag: str = "c", seed_base: int | None = None):
        g = self.goal
        gaits, ids, seeds = [], [], []
        for a in alphas:
            k = self._eval_count
            self._eval_count += 1
            gaits.append(arrays_to_trajectory(self.problem.joint_names, self.problem.times, self.problem.gait(a)))
            ids.append(f"{self.run_name}/{tag}{k:05d}")
            seeds.append(seed_of(g.seed if seed_base is None else seed_base, k, g.repetitions))
        out = self.node.evaluate_gaits(gaits, ids, g.repetitions, seeds, self.goal_handle,
                                       max_workers=self.max_workers, stabilizer=g.stabilizer)
        self.evaluations.extend(out)
        return out

    def _verify(self, alpha) -> Evaluation:
        """``VERIFY_RUNS`` runs of ``alpha`` on fresh noise (a seed stream the search never uses),
        spread over the workers as goals of ``repetitions`` runs; stable only if every run is."""
        g = self.goal
        n = max(1, -(-VERIFY_RUNS // g.repetitions))
        parts = self._evaluate_alphas([alpha] * n, tag="verify", seed_base=g.seed + 7_777_777)
        bad = [e for e in parts if not e.stable]
        return Evaluation(stable=not bad, reason=bad[0].reason if bad else "",
                          falls=sum(e.falls for e in parts),
                          min_regularity=min(e.min_regularity for e in parts),
                          lateral_swing=[s for e in parts for s in e.lateral_swing],
                          forward_distance=[s for e in parts for s in e.forward_distance])

    def incidents(self) -> list:
        """The pool's re-dispatches during this run (``worker_pool.Incident``)."""
        return list(self.node.pool.incidents[self._incidents0:])

    def _worker_trials(self) -> str:
        """``/sim0: 12 trials, /sim1: 3 trials``: the trials each worker completed in this run."""
        counts = {ns: w.trials - self._trials0.get(ns, 0) for ns, w in sorted(self.node.pool.workers.items())}
        return ", ".join(f"{ns or '/'}: {n} trials" for ns, n in counts.items() if n > 0) or "none"

    def _pool_note(self) -> str:
        incidents = self.incidents()
        if not incidents:
            return ""
        lost = sorted({i.namespace or "/" for i in incidents})
        return (f"; {len(incidents)} trial(s) re-dispatched after losing worker(s) {', '.join(lost)} "
                f"({incidents[0]}); trials per worker: {self._worker_trials()}")

    def _on_iteration(self, rec):
        self.history.append(rec)
        names = list(self.problem.group_names)
        alpha = [float(x) for x in rec.alpha]
        fb = OptimizeGait.Feedback(iteration=rec.iteration, evaluations=rec.evaluations,
                                   similarity=float(rec.similarity), alpha=alpha, joint_groups=names,
                                   candidate_similarity=float(rec.candidate_similarity),
                                   candidate_stable=bool(rec.candidate_stable))
        self.goal_handle.publish_feedback(fb)
        self.node.publish_progress(OptimizationProgress(
            run_name=self.run_name, method=self.goal.method, iteration=rec.iteration,
            evaluations=rec.evaluations, similarity=float(rec.similarity),
            candidate_similarity=float(rec.candidate_similarity), candidate_stable=bool(rec.candidate_stable),
            joint_groups=names, alpha=alpha, delta_alpha=[float(x) for x in rec.delta_alpha]))
        return None

    def execute(self) -> OptimizeGait.Result:
        g = self.goal
        self.problem = problem_from_trajectories(*self.node.wait_references(self.goal_handle),
                                                 balance=g.balance)
        self.run_name = g.run_name or f"{g.method}_{_dt.datetime.now():%Y%m%d_%H%M%S}_s{g.seed}"
        self.workers = self.node.wait_for_workers(self.goal_handle)
        if self.max_workers > 0:
            self.workers = min(self.workers, self.max_workers)
        bag_path = self.node.start_recording(self.run_name)
        self.run_name = bag_path.name
        log = self.node.get_logger()
        log.info(f"run {self.run_name}: {g.method}, balance {g.balance}, stabilizer {g.stabilizer}, "
                 f"confirmations {g.confirmations}, delta_alpha {g.delta_alpha}, D {g.candidates}, "
                 f"{g.max_iterations} iterations, {g.repetitions} runs per evaluation, bag {bag_path}; "
                 f"sim workers now: {self.node.pool.describe()}")

        zeros = np.zeros(len(self.problem.group_names))
        initial = self._evaluate_alphas([zeros], tag="initial")[0]
        if not initial.stable:
            log.warning(f"the initial gait itself was judged unstable ({initial.reason}); "
                        "optimising anyway, every accepted candidate must pass")
        opt = make_optimizer(
            g.method, self.problem.weights, delta_alpha=g.delta_alpha, seed=g.seed,
            batch_size=max(1, self.workers),
            candidates=g.candidates if g.method in ("hill_climbing", "policy_gradient", "cma_es") else None,
            step_size=g.step_size if g.method == "policy_gradient" else None,
            convergence_threshold=g.convergence_threshold if g.convergence_threshold > 0 else None,
            confirmations=g.confirmations, **self.problem.optimizer_params(g.method))

        def evaluate(alphas):
            out = [e.stable for e in self._evaluate_alphas(alphas)]
            opt.batch_size = self._batch_size()
            return out
        result = opt.optimize(evaluate, max_iterations=g.max_iterations, callback=self._on_iteration,
                              should_stop=lambda: self.node.should_stop(self.goal_handle))
        stopped = self.node.stopping() and not self.goal_handle.is_cancel_requested
        cancelled = bool(result.cancelled) or self.goal_handle.is_cancel_requested or stopped

        best = np.asarray(result.alpha, dtype=float)
        similarity = float(result.similarity)
        final, note = None, ""
        if not cancelled:
            v = verified_best(best, similarity, self.history, self._verify)
            best, similarity, final, note = v.alpha, v.similarity, v.evaluation, v.note
            log.info(f"final gait: similarity {similarity:.4f}, {note}")
        optimized = self.problem.gait(best)
        res = OptimizeGait.Result(
            similarity=similarity, alpha=[float(a) for a in best],
            joint_groups=list(self.problem.group_names),
            optimized_gait=arrays_to_trajectory(self.problem.joint_names, self.problem.times, optimized),
            evaluations=int(self._eval_count), iterations=int(result.iterations), bag_path=str(bag_path),
            stable=bool(final.stable) if final is not None else bool(result.similarity == 0.0 and initial.stable),
            initial_lateral_swing=_mean(initial.lateral_swing),
            optimized_lateral_swing=_mean(final.lateral_swing) if final is not None else math.nan,
            message=("stopped (the optimizer is shutting down): best stable gait so far" if stopped
                     else "cancelled: best stable gait so far" if cancelled
                     else f"{result.stop_reason}; final gait {note}") + self._pool_note())
        self._write_report(bag_path, res, initial, final, optimized)
        if cancelled:
            end_goal(self.goal_handle, canceled=True)
        else:
            self.goal_handle.succeed()
        log.info(f"run {self.run_name} done: similarity {res.similarity:.4f}, {res.evaluations} evaluations, "
                 f"final gait {'stable' if res.stable else 'NOT stable'}")
        return res

    def _write_report(self, bag_path, res, initial, final, optimized):
        from gait_optimizer_node.report import plot_alpha_history, plot_trajectories
        p = self.problem
        plot_trajectories(bag_path / "trajectories.png", p.joint_names, p.times, p.human, p.robot, optimized,
                          title=f"{self.goal.method}: similarity {res.similarity:.3f}")
        if self.history:
            alphas = [np.zeros(len(p.group_names))] + [r.alpha for r in self.history]
            sims = [0.0] + [r.similarity for r in self.history]
            plot_alpha_history(bag_path / "alpha.png", p.group_names, alphas, sims,
                               title=f"change factor per joint group ({self.goal.method})")
        swing0, swing1 = res.initial_lateral_swing, res.optimized_lateral_swing
        change = 100.0 * (swing1 - swing0) / swing0 if swing0 > 0 and math.isfinite(swing1) else math.nan
        lines = [
            f"run:                 {self.run_name}",
            f"method:              {self.goal.method}",
            f"balance, stabilizer: {self.goal.balance}, {self.goal.stabilizer}",
            f"parameters:          delta_alpha={self.goal.delta_alpha} D={self.goal.candidates} "
            f"eta={self.goal.step_size} max_iterations={self.goal.max_iterations} seed={self.goal.seed} "
            f"repetitions={self.goal.repetitions} confirmations={self.goal.confirmations}",
            f"similarity (Eq. 4):  {res.similarity:.4f}",
            f"iterations:          {res.iterations}",
            f"evaluations:         {res.evaluations}",
            f"final gait stable:   {res.stable}" + (f" ({len(final.lateral_swing)} fresh-noise runs, {final.falls} falls"
                                                      f"{'; ' + final.reason if final.reason else ''})" if final is not None else ""),
            f"final gait note:     {res.message}",
            f"lateral swing:       initial {swing0:.4f} m -> optimised {swing1:.4f} m ({change:+.1f} %)",
            f"stop:                {res.message}",
            f"sim workers:         {self._worker_trials()}",
        ] + [f"re-dispatched:       {i} ({_dt.datetime.fromtimestamp(i.wall_time):%H:%M:%S})"
             for i in self.incidents()] + [
            "alpha per joint group:",
        ] + [f"  {n:16s} {a:.3f}" for n, a in zip(res.joint_groups, res.alpha)]
        (bag_path / "summary.txt").write_text("\n".join(lines) + "\n")
        # the executed trajectories as CSV (header time_s,<joints>, radians; the preprocess CLI's
        # format), for `ros2 run gait_sim_node render --compare` and for other tools
        from gait_sim_node.gait import write_trajectory_csv
        for name, traj in (("initial_gait.csv", p.robot), ("optimized_gait.csv", optimized)):
            write_trajectory_csv(bag_path / name, p.joint_names, p.times, traj)


def end_goal(goal_handle, canceled: bool) -> None:
    """End ``goal_handle``: CANCELED when its cancel was requested and ``canceled``, else ABORTED
    (a goal stopped by the node's shutdown). Quietly nothing when the goal or the context is
    already gone (Ctrl-C)."""
    try:
        if canceled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif goal_handle.is_active:
            goal_handle.abort()
    except Exception:      # the context ended under us: the client is gone with it
        pass


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else math.nan
