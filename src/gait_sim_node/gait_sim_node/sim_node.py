"""The simulator node ``gait_sim`` (``ros2 run gait_sim_node sim``): one MuJoCo HOAP-2 worker.

Namespace it to make a pool of workers (``--ros-args -r __ns:=/sim1``); every name below except
``/robot_gait`` is relative, so worker ``/sim1`` serves ``/sim1/execute_gait`` and publishes
``/sim1/foot_pressure_series``, ``/sim1/joint_states`` and ``/sim1/foot_pressure``. Several ``SimNode`` objects may live in one
process (each owns its own ``MjModel``/``MjData``/``TrialRunner``; there is no module state).

Interface
---------
``execute_gait`` (gait_interfaces/ExecuteGait, action server)
    Goal: ``trial_id`` (non-empty), ``gait`` (JointTrajectory: HOAP-2 joint names, radians, one point per
    control sample at 100 Hz, a whole number of the initial gait's cycles; the first point's
    ``time_from_start`` is taken as t = 0), ``repetitions`` (0 = parameter ``repetitions_default``),
    ``seed``/``use_seed``. The goal callback REJECTS (reason logged, node stays up) unknown or
    duplicate joint names, points whose ``positions`` length differs from ``joint_names``, NaN/inf,
    wrong sampling, a length that is not whole cycles, and out-of-limit angles
    (``trial.validate_gait`` names the problem). Joints the gait lacks follow the initial gait.
    Execution: run k (0-based) is one ``TrialRunner.run(candidate, repetitions=1, seed=s_k)``
    with ``s_k = goal.seed + k`` (mod 2**32) if ``use_seed``, else the next seed of the node's
    own sequence (``SeedSequence([seed, n])`` for the node's n-th run; deterministic per node).
    Feedback after every run; cancellable between runs and within a run (the runner polls every
    10 control samples). Trials of one node run one at a time (later goals wait in turn).
``foot_pressure_series`` (gait_interfaces/FootPressureSeries, RELIABLE, VOLATILE, KEEP_LAST 100)
    One message per COMPLETED run k, published as soon as the run ends (before its feedback),
    from the trial runner's RunOutcome: ``trial_id``, ``repetition = k``, ``runs_in_trial`` =
    the trial's repetitions, ``last_in_trial = (k == repetitions - 1)``, ``run_start`` (node sim
    time [s]), and per executed candidate sample ``stamps`` [s since run_start], ``phase``
    (all PHASE_CANDIDATE) and the four sole forces [N]; ``fell``, ``fall_time`` [s since
    run_start], ``fall_reason``, ``n_cycles``. Header stamp = sim time of the run's last sample.
    A trial that ends early (cancel, error, shutdown) is closed by one message with
    ``repetition = -1``, ``last_in_trial = true``, ``runs_in_trial`` = runs completed, no
    samples. A run interrupted by a cancel has no outcome and no series. The stability monitor
    judges from this topic only. Why this QoS: see ``FOOT_PRESSURE_SERIES_QOS``.
``robot_state_series`` (gait_interfaces/RobotStateSeries, as foot_pressure_series' QoS) —
    One message per COMPLETED run, right before its series, while either stream below is on
    (rate > 0): every sample the two streams are decimated to (joint states and sole forces,
    with index, stamps and phase), whether or not anyone subscribes to the streams. The run
    recorder bags ``joint_states`` and ``foot_pressure`` from it (gait_recorder.stream_batch).
``joint_states`` (sensor_msgs/JointState, sensor-data QoS) — only while a trial runs and the
    topic has a subscriber (checked every ``streams.LIVE_CHECK_EVERY`` control samples: rclpy
    pays for a publish whether anyone reads or not)
    All 25 HOAP-2 joints (``model.ALL_JOINTS`` order), position [rad], velocity [rad/s],
    effort = actuator force [N·m]; stamp = the node's simulated time [s]. Every k-th control
    sample, k from ``joint_states_rate`` (0 = ``publish_rate``).
``foot_pressure`` (gait_interfaces/FootPressure, sensor-data QoS) — only while a trial runs
    and the topic has a subscriber (as joint_states)
    For live viewers and bags; no verdict depends on it. Every k-th control sample, k =
    round(100 Hz / ``publish_rate``) (default 25 Hz; 0 = not published): ``trial_id``,
    ``repetition`` (= k), ``phase`` (the runner's phase), the four sole forces [N] (LF, LB, RF,
    RB). ``run_end`` / ``fell`` are no longer set (always false): run and trial boundaries are
    in the series.
    The runner calls the node back only on the samples a stream can publish (``sample_every`` =
    gcd of the two decimations) and checks for falls in 25-sample blocks before it does, so the
    streams leave in bursts of one block (0.25 s simulated) and never carry a sample after a fall.
``robot_description`` (std_msgs/String, transient-local, reliable, depth 1) — published once at
    start-up: the URDF generated from the loaded MJCF (``urdf.RobotFrames``; links = bodies,
    named with ``frame_prefix``; the 25 joints with the MJCF's names).
``/tf`` (tf2_msgs/TFMessage, ABSOLUTE name, reliable, volatile, keep last 100 = tf2's broadcaster
    QoS) — while a trial runs and /tf has a subscriber, every k-th control sample (k from ``tf_rate``, Hz of simulated
    time; 0 = off) and once at start-up (the standing keyframe): the transforms of every link,
    ``world`` -> root and parent -> child, stamped with the node's simulated time. Every worker
    of a pool publishes here; ``frame_prefix`` keeps their frames apart.
``/robot_gait`` (trajectory_msgs/JointTrajectory, ABSOLUTE name, transient-local, reliable,
    depth 1) — published once at start-up: the initial gait's five cycles over the 21 walking
    joints, one point per control sample, ``time_from_start`` from 0. Every worker publishes the
    same gait there (same parameters), so a late subscriber gets it from any of them.

Time stamps: the node keeps its own simulated clock [s], starting at 0 and advancing by each
run's simulated duration, so stamps increase monotonically over runs and trials (our choice;
MuJoCo's ``data.time`` restarts at 0 every run). No ``/clock`` is published (several workers
would fight over it).

Parameters (see ``_declare_parameters``; read-only ones are fixed at start-up, the others may be
changed at run time and take effect at the next trial; bad values are rejected with a reason):
``model``, ``initial_gait``, ``cpg.<field>`` (one per ``gait.CPGParams`` field), ``noise``,
``seed``, ``publish_rate`` (per-sample streams, default 25 Hz, 0 = off), ``joint_states_rate``
(our addition, 0 = publish_rate), ``tf_rate`` (poses on /tf, default 5 Hz, 0 = off),
``frame_prefix`` (read-only; default from the namespace: '' or 'sim1/'),
``real_time_factor``, ``repetitions_default``.

Threading: the action's execute callback is a coroutine that runs the trial on a thread of its
own (``spin.run_in_thread``; trials queue on a lock, one at a time), so a SingleThreadedExecutor
serves goal, cancel and result requests meanwhile (``spin.run_in_thread`` says why not a
MultiThreadedExecutor).
"""
from __future__ import annotations

import dataclasses
import pathlib
import threading
import time

import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.action import ExecuteGait
from gait_interfaces.msg import FootPressure, FootPressureSeries, RobotStateSeries

try:        # ROS 2's tf2_msgs, or the workspace's vendor/tf2_msgs (setup.sh builds it where missing)
    from tf2_msgs.msg import TFMessage
except ImportError:     # pragma: no cover - a workspace built without it: no /tf (logged)
    TFMessage = None

from . import gait as gait_mod
from .qos import LATCHED_QOS, SENSOR_QOS, SERIES_QOS
from . import model as model_mod
from . import trial as trial_mod
from . import urdf as urdf_mod
from .method import RUNS_PER_EVALUATION, SEQUENCE_CYCLES
from .namespaces import SERIES_TOPIC, STATE_SERIES_TOPIC
# The node's logic without the node (re-exported: part of this module's API, tested through it)
from .sim_messages import (TfTemplate, gait_to_trajectory, outcome_to_series,  # noqa: F401
                           trajectory_to_gait, trial_close_series)
from .sim_params import (CONTROL_RATE_HZ, DEFAULT_INITIAL_GAIT, DEFAULT_JOINT_STATES_RATE_HZ,  # noqa: F401
                         DEFAULT_NOISE_SCALE, DEFAULT_PUBLISH_RATE_HZ, DEFAULT_REAL_TIME_FACTOR, DEFAULT_SEED,
                         DEFAULT_TF_RATE_HZ,
                         MAX_REPETITIONS, frame_prefix_for, run_seed, stream_every, validate_parameter)
from .goal_runs import execute_runs, seeds_for
from .streams import StreamPublisher
from .trial import scaled_noise  # noqa: F401  (part of this module's API; tested here)

#: Cycles of the initial gait published on /robot_gait (the method's five-cycle sequences).
INITIAL_CYCLES = SEQUENCE_CYCLES

#: /foot_pressure and /joint_states: sensor data (best effort, keep last 5). The streams are for
#: live viewers and bags only; no verdict depends on a sample arriving, and a best-effort writer
#: never holds the simulation up for a slow reader.
FOOT_PRESSURE_QOS = SENSOR_QOS
JOINT_STATES_QOS = SENSOR_QOS
#: foot_pressure_series: RELIABLE, because each run's series is the only copy of the data its
#: verdict is computed from; KEEP_LAST 100 (one message per run of ~10-20 s simulated time, so
#: a reader may lag ~20 five-run trials behind before anything is lost; ~25 KB each). VOLATILE,
#: not transient-local: a monitor that starts or restarts late would otherwise be handed old
#: runs and publish verdicts again for trials already decided (the optimizer has counted them).
#: (SERIES_DEPTH = 100, from gait_sim_node.qos.)
FOOT_PRESSURE_SERIES_QOS = SERIES_QOS
#: s a run's series waits, at most, for every subscriber the graph shows to have matched this
#: publisher (volatile: a subscriber the graph lists but DDS has not matched yet would miss it;
#: seen in CI with a monitor started together with the worker, 1 s after it was listed).
SERIES_MATCH_WAIT_S = 5.0
#: robot_state_series: the run's stream samples for the bag, reliable like the series (a bag
#: should hold every run), volatile (a late recorder has no open bag for old runs).
ROBOT_STATE_SERIES_QOS = SERIES_QOS
#: /robot_gait: latched for late subscribers.
ROBOT_GAIT_QOS = LATCHED_QOS

#: robot_description: latched (transient-local, reliable, depth 1), as robot_state_publisher
#: offers it, so RViz2's RobotModel / Foxglove get it whenever they connect.
ROBOT_DESCRIPTION_QOS = LATCHED_QOS
#: /tf: what tf2's TransformBroadcaster offers (reliable, volatile, keep last 100). Not sensor
#: data: tf2's TransformListener (RViz2) subscribes RELIABLE, and a best-effort writer would
#: never match it. A reliable KEEP_LAST writer does not wait for slow readers either: it
#: overwrites its oldest sample.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)

_DYNAMIC_PARAMS = ("noise", "seed", "publish_rate", "joint_states_rate", "tf_rate", "real_time_factor",
                   "repetitions_default")


# The helpers without node state are in sim_params (parameters), sim_messages (conversions)
# and streams (the per-sample streams); this module wires them to topics, parameters, actions.

#: Seconds a finished ExecuteGait goal (request with its ~0.5 MiB candidate gait, and result) stays
#: in the action server. rclpy's default is 900 s: the soak grew RSS by 112 % over 1,000
#: evaluations with it. The optimizer asks for the result as soon as a goal is accepted.
RESULT_TIMEOUT_S = 30


class SimNode(Node):
    """The ``gait_sim`` node: a HOAP-2 MuJoCo worker serving ``execute_gait`` (see module doc).

    ``kwargs`` go to ``rclpy.node.Node`` (``namespace=``, ``parameter_overrides=``,
    ``context=``, ...). Raises ``ValueError`` naming the parameter when a parameter is invalid.
    """

    def __init__(self, **kwargs):
        super().__init__("gait_sim", **kwargs)
        self._declare_parameters()
        self._check_initial_parameters()
        p = self._param
        # --- model, initial gait, trial runner (all per node: a pool lives in one process)
        model_path = str(pathlib.Path(p("model")).expanduser())
        try:
            self.model = model_mod.load_model(model_path)
        except Exception as exc:  # mujoco raises ValueError with the XML error text
            raise ValueError(f"model: cannot load {model_path}: {exc}") from exc
        try:
            model_mod.joint_ids(self.model, model_mod.ALL_JOINTS)
        except ValueError as exc:
            raise ValueError(f"model {model_path} is not a HOAP-2 model: {exc}") from exc
        self.initial_gait = self._make_initial_gait()
        try:
            trial_mod.validate_gait(self.model, self.initial_gait, CONTROL_RATE_HZ)
        except ValueError as exc:
            raise ValueError(f"initial_gait {p('initial_gait')!r} does not fit the model: {exc}") from exc
        self._noise_scale = float(p("noise"))
        self.runner = trial_mod.TrialRunner(model=self.model, initial_gait=self.initial_gait,
                                            noise=scaled_noise(self._noise_scale),
                                            control_rate=CONTROL_RATE_HZ,
                                            timing=trial_mod.TrialTiming.for_gait(self.initial_gait))
        self._seed_base = int(p("seed"))
        self._seed_count = 0            # runs drawn from the node's own seed sequence
        self._sim_clock = 0.0           # the node's simulated time [s] (stamps)
        self._trial_lock = threading.Lock()
        self.last_rejection = ""        # reason of the last rejected goal (also logged)
        self._stop = threading.Event()

        # --- topics (relative names, except the shared /robot_gait)
        self._js_pub = self.create_publisher(JointState, "joint_states", JOINT_STATES_QOS)
        self._fp_pub = self.create_publisher(FootPressure, "foot_pressure", FOOT_PRESSURE_QOS)
        self._series_pub = self.create_publisher(FootPressureSeries, SERIES_TOPIC,
                                                 FOOT_PRESSURE_SERIES_QOS)
        self._state_series_pub = self.create_publisher(RobotStateSeries, STATE_SERIES_TOPIC,
                                                       ROBOT_STATE_SERIES_QOS)
        self._gait_pub = self.create_publisher(JointTrajectory, "/robot_gait", ROBOT_GAIT_QOS)
        # --- what a viewer needs to draw the robot: the URDF (latched) and the poses on /tf
        self.frames = urdf_mod.RobotFrames(self.model, prefix=p("frame_prefix"),
                                           joint_names=self.runner.joint_names)
        self.robot_description = self.frames.urdf()
        self._description_pub = self.create_publisher(String, "robot_description", ROBOT_DESCRIPTION_QOS)
        self._description_pub.publish(String(data=self.robot_description))
        self._tf_pub = None
        if TFMessage is None:
            self.get_logger().warn("tf2_msgs is not importable: no poses on /tf (build vendor/tf2_msgs: "
                                   "./setup.sh)")
        else:
            self._tf_pub = self.create_publisher(TFMessage, "/tf", TF_QOS)
            self._tf_template = TfTemplate(self.frames.frames)
            self._tf_values = self.frames.transforms(np.r_[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                                                     np.zeros(len(self.runner.joint_names)))
            self.tf_published = 0
            # the standing pose (home keyframe) once, so a viewer already connected sees the robot
            home = self.model.key_qpos[0] if self.model.nkey else None
            if home is not None:
                self.publish_poses(home[self.runner.base_qadr], home[self.runner.qadr], self._sim_clock)
        self._pub = StreamPublisher(self, self.runner.joint_names)
        self.robot_gait_msg = gait_to_trajectory(self.initial_gait)
        self._gait_pub.publish(self.robot_gait_msg)

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._action = ActionServer(
            self, ExecuteGait, "execute_gait", execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _req: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(), result_timeout=RESULT_TIMEOUT_S)
        g = self.initial_gait
        self.get_logger().info(
            f"ready: {self.resolve_topic_name('execute_gait')} | initial gait {p('initial_gait')!r}: "
            f"{g.n_cycles} cycles x {g.cycle_period:.3f} s, {len(g.times)} points, "
            f"{len(g.joint_names)} joints | noise x{self._noise_scale:g}, seed {self._seed_base}, "
            f"publish {p('publish_rate'):g} Hz, /tf {p('tf_rate'):g} Hz"
            f"{' (frames ' + repr(p('frame_prefix')) + '*)' if p('frame_prefix') else ''}, "
            f"real-time factor {p('real_time_factor'):g}")

    def publish_poses(self, base_qpos, joint_q, stamp_s: float) -> None:
        """Publish every link's transform on /tf for one state (``base_qpos``: the free joint's
        7 qpos; ``joint_q``: joint angles in the runner's order), stamped ``stamp_s`` [s sim]."""
        values = self.frames.transforms(base_qpos, joint_q, out=self._tf_values)
        self._tf_pub.publish(self._tf_template.fill(values, stamp_s))
        self.tf_published += 1

    # ---------------------------------------------------------------- parameters
    def _declare_parameters(self) -> None:
        ro = dict(read_only=True)
        self.declare_parameter("model", str(model_mod.SCENE_XML), ParameterDescriptor(
            description="MJCF scene of the HOAP-2 (path); default the package's models/scene.xml", **ro))
        self.declare_parameter("initial_gait", DEFAULT_INITIAL_GAIT, ParameterDescriptor(
            description="the robot's initial stable gait: 'cpg' (central pattern generator, "
                        "cpg.* parameters) or the path of a HOAP-2 CSV motion file", **ro))
        for f in dataclasses.fields(gait_mod.CPGParams):
            default = float(getattr(gait_mod.CPGParams(), f.name))
            self.declare_parameter(f"cpg.{f.name}", default, ParameterDescriptor(
                description=f"CPG parameter {f.name} (gait.CPGParams; SI units: s, m, rad); "
                            "used when initial_gait = 'cpg'", **ro))
        self.declare_parameter("noise", DEFAULT_NOISE_SCALE, ParameterDescriptor(
            description="scale of the trial runner's seeded run noise: 1 = its default "
                        "(trial.NoiseConfig), 0 = deterministic runs",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=100.0, step=0.0)]))
        self.declare_parameter("seed", DEFAULT_SEED, ParameterDescriptor(
            description="base of the node's own run-seed sequence (goals with use_seed=false)",
            integer_range=[IntegerRange(from_value=0, to_value=2 ** 62, step=1)]))
        self.declare_parameter("publish_rate", DEFAULT_PUBLISH_RATE_HZ, ParameterDescriptor(
            description="Hz of SIMULATED time for the per-sample streams joint_states/foot_pressure "
                        f"(every k-th control sample, k = round({CONTROL_RATE_HZ:g} / publish_rate)); "
                        "0 = no stream (verdicts come from foot_pressure_series either way)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=CONTROL_RATE_HZ, step=0.0)]))
        self.declare_parameter("joint_states_rate", DEFAULT_JOINT_STATES_RATE_HZ, ParameterDescriptor(
            description="Hz of simulated time for joint_states only; 0 = publish_rate (foot_pressure "
                        "keeps publish_rate)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=CONTROL_RATE_HZ, step=0.0)]))
        self.declare_parameter("tf_rate", DEFAULT_TF_RATE_HZ, ParameterDescriptor(
            description="Hz of SIMULATED time for the robot's poses on /tf (tf2_msgs/TFMessage, every "
                        f"link; every k-th control sample, k = round({CONTROL_RATE_HZ:g} / tf_rate)); "
                        "0 = none. Takes effect at the next trial",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=CONTROL_RATE_HZ, step=0.0)]))
        self.declare_parameter("frame_prefix", frame_prefix_for(self.get_namespace()), ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="prefix of the robot's link (TF frame) names in robot_description and on /tf: "
                        "by default the worker's namespace ('' in the root namespace, 'sim1/' in /sim1), "
                        "so the robots of a pool are told apart on the one /tf",
            additional_constraints="empty, or a relative name ending in '/'", **ro))
        self.declare_parameter("real_time_factor", DEFAULT_REAL_TIME_FACTOR, ParameterDescriptor(
            description="simulated seconds per wall second: 0 = as fast as possible, 1 = real time",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1000.0, step=0.0)]))
        self.declare_parameter("repetitions_default", RUNS_PER_EVALUATION, ParameterDescriptor(
            description="runs per trial when a goal asks for repetitions = 0",
            integer_range=[IntegerRange(from_value=1, to_value=MAX_REPETITIONS, step=1)]))

    def _param(self, name: str):
        return self.get_parameter(name).value

    def _check_initial_parameters(self) -> None:
        names = ["model", "initial_gait", "frame_prefix", *_DYNAMIC_PARAMS,
                 *(f"cpg.{f.name}" for f in dataclasses.fields(gait_mod.CPGParams))]
        for n in names:
            why = validate_parameter(n, self._param(n))
            if why:
                raise ValueError(f"parameter {why}")

    def _on_set_parameters(self, params) -> SetParametersResult:
        for prm in params:
            why = validate_parameter(prm.name, prm.value)
            if why:
                self.get_logger().warn(f"rejected parameter change: {why}")
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    def _make_initial_gait(self) -> gait_mod.Gait:
        src = self._param("initial_gait")
        if src == "cpg":
            kw = {f.name: float(self._param(f"cpg.{f.name}")) for f in dataclasses.fields(gait_mod.CPGParams)}
            return gait_mod.cpg_gait(gait_mod.CPGParams(**kw), n_cycles=INITIAL_CYCLES,
                                     control_rate=CONTROL_RATE_HZ)
        try:
            return gait_mod.load_motion_file(pathlib.Path(src).expanduser(), control_rate=CONTROL_RATE_HZ,
                                             n_cycles=INITIAL_CYCLES)
        except (OSError, ValueError) as exc:
            raise ValueError(f"initial_gait: cannot use motion file {src!r}: {exc}") from exc

    # ---------------------------------------------------------------- action
    def _on_goal(self, goal: ExecuteGait.Goal) -> GoalResponse:
        """Accept a goal only if its gait can be executed; log the reason otherwise."""
        try:
            if not goal.trial_id:
                # "" marks idle samples on foot_pressure: the stability monitor would ignore the trial
                raise ValueError("trial_id must not be empty")
            trial_mod.stabilizer_config(goal.stabilizer)
            if goal.repetitions > MAX_REPETITIONS:
                raise ValueError(f"repetitions {goal.repetitions} > {MAX_REPETITIONS}")
            trajectory_to_gait(goal.gait, self.initial_gait, self.model)
        except ValueError as exc:
            self.last_rejection = str(exc)
            self.get_logger().error(f"rejected goal (trial {goal.trial_id!r}): {exc}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _should_stop(self, goal_handle) -> bool:
        return goal_handle.is_cancel_requested or self._stop.is_set() or not self.context.ok()

    async def _execute(self, goal_handle):
        from gait_sim_node.spin import run_in_thread
        return await run_in_thread(self, self._execute_blocking, goal_handle,
                                   name=f"trial:{goal_handle.request.trial_id}")

    def _await_series_matches(self) -> None:
        """Until the series publishers have matched every subscriber in the graph (or
        SERIES_MATCH_WAIT_S): the graph cache learns of a new subscription before DDS matches it.
        One cheap check each once they agree (the steady state)."""
        deadline = time.monotonic() + SERIES_MATCH_WAIT_S
        for pub in (self._state_series_pub, self._series_pub):
            while (pub.get_subscription_count() < self.count_subscribers(pub.topic_name)
                   and time.monotonic() < deadline and not self._shutting_down()):
                time.sleep(0.01)

    def _execute_blocking(self, goal_handle):
        with self._trial_lock:        # one trial at a time per worker; later goals wait here
            return self._run_trial(goal_handle)

    def _run_trial(self, goal_handle) -> ExecuteGait.Result:
        goal = goal_handle.request
        log = self.get_logger()
        result = ExecuteGait.Result()
        candidate = trajectory_to_gait(goal.gait, self.initial_gait)   # validated in _on_goal
        reps = int(goal.repetitions) or int(self._param("repetitions_default"))
        self.runner.stabilizer = trial_mod.stabilizer_config(goal.stabilizer)   # validated in _on_goal
        noise = float(self._param("noise"))
        if noise != self._noise_scale:
            self.runner.noise = scaled_noise(noise)
            self._noise_scale = noise
        if int(self._param("seed")) != self._seed_base:
            self._seed_base, self._seed_count = int(self._param("seed")), 0
        rate = float(self._param("publish_rate"))
        js_rate = float(self._param("joint_states_rate"))
        pub = self._pub
        pub.start_trial(goal.trial_id, stream_every(rate), stream_every(js_rate if js_rate > 0 else rate),
                        float(self._param("real_time_factor")), self._sim_clock,
                        every_tf=stream_every(float(self._param("tf_rate"))))

        def emit(states, series) -> None:
            self._await_series_matches()
            if states is not None:
                self._state_series_pub.publish(states)
            self._series_pub.publish(series)

        def feedback(k: int, out) -> None:
            goal_handle.publish_feedback(ExecuteGait.Feedback(
                repetition=k, repetitions=reps, fell=bool(out.fell),
                lateral_swing=float(out.lateral_swing), forward_distance=float(out.forward_distance)))

        t0 = time.perf_counter()
        done = execute_runs(self.runner, candidate, goal.trial_id, reps,
                            seeds_for(goal.use_seed, goal.seed, self._next_own_seed), pub, self._sim_clock,
                            should_stop=lambda: self._should_stop(goal_handle), emit=emit, feedback=feedback,
                            shutting_down=self._shutting_down)
        self._sim_clock = done.sim_clock
        outcomes, closed, error = done.outcomes, done.closed, done.error
        if error:
            log.error(f"trial {goal.trial_id!r} failed: {error}")
        if self._shutting_down():
            # Ctrl-C / destroy_node: the middleware may be gone; close what can still be closed
            # and do not raise out of the executor thread
            try:
                if not closed:
                    self._series_pub.publish(trial_close_series(goal.trial_id, len(outcomes), self._sim_clock))
                goal_handle.abort()
            except Exception:  # context invalid: nothing can be published any more
                pass
            return self._result(result, outcomes, f"node shutting down after {len(outcomes)}/{reps} runs")
        # close the trial whatever happened (the stability monitor waits for its last message)
        if not closed:
            try:
                self._series_pub.publish(trial_close_series(goal.trial_id, len(outcomes), self._sim_clock))
            except Exception as exc:
                log.warn(f"could not publish the trial close of {goal.trial_id!r}: {exc}")
        wall = time.perf_counter() - t0
        summary = f"{len(outcomes)}/{reps} runs, {sum(o.fell for o in outcomes)} fell, {wall:.2f} s wall"
        if error:
            message = f"aborted after {summary}: {error}"
            goal_handle.abort()
        elif goal_handle.is_cancel_requested:
            message = f"cancelled after {summary}"
            goal_handle.canceled()
        else:
            message = summary
            goal_handle.succeed()
        log.info(f"trial {goal.trial_id!r}: {message}")
        return self._result(result, outcomes, message)

    def _shutting_down(self) -> bool:
        return self._stop.is_set() or not self.context.ok()

    def _next_own_seed(self) -> int:
        """The next seed of the node's own run-seed sequence (goals with use_seed = false)."""
        seed = run_seed(self._seed_base, self._seed_count)
        self._seed_count += 1
        return seed

    @staticmethod
    def _result(result: ExecuteGait.Result, outcomes, message: str) -> ExecuteGait.Result:
        """Fill ``result`` from the completed runs' outcomes."""
        result.runs = len(outcomes)
        result.fell = [bool(o.fell) for o in outcomes]
        result.falls = sum(result.fell)
        result.lateral_swing = [float(o.lateral_swing) for o in outcomes]
        result.forward_distance = [float(o.forward_distance) for o in outcomes]
        result.fall_time = [float(o.fall_time) for o in outcomes]
        result.fall_reason = [str(o.fall_reason) for o in outcomes]
        result.message = message
        return result

    # ---------------------------------------------------------------- shutdown
    def destroy_node(self) -> None:
        """Stop a running trial (it is closed and its goal aborted), then destroy the node."""
        self._stop.set()
        if self._trial_lock.acquire(timeout=10.0):
            self._trial_lock.release()
        self._action.destroy()
        super().destroy_node()


def main(args=None) -> int:
    """``ros2 run gait_sim_node sim [--ros-args -r __ns:=/sim1 -p noise:=0.5 ...]``: one simulator
    worker until Ctrl-C / SIGTERM (exit 0); bad parameters: one line, exit 2 (gait_sim_node.spin)."""
    from gait_sim_node.spin import node_parser, run_main
    prog = "ros2 run gait_sim_node sim"
    # a trial runs on a thread of its own (_execute); the executor serves goal/cancel requests
    # and parameters meanwhile (destroy_node stops a running trial first)
    return run_main(prog, lambda _opts: [SimNode()], args, parser=node_parser(
        prog, "One HOAP-2 simulator worker: the <ns>/execute_gait action server (namespace it for a pool)."))


if __name__ == "__main__":
    raise SystemExit(main())
