"""The sim node's parameters without the node: defaults, validation and the values derived from
them (stream decimation, frame prefix, run seeds). Plain Python (numpy only: no rclpy, no MuJoCo
at import, so ``graph`` takes its option defaults from here), unit-tested without ROS;
``sim_node.SimNode`` declares the parameters and calls :func:`validate_parameter`."""
from __future__ import annotations

import math
import pathlib
from typing import Optional

import numpy as np

from .method import CONTROL_RATE_HZ  # noqa: F401  (re-exported: the sim node's control rate)

#: Stabiliser names as goals and command lines give them (``trial.stabilizer_config``): "none" =
#: open loop, as in the paper; "ankle" = the IMU ankle stabiliser. Here, not in ``trial``, so that
#: a command line lists them without loading MuJoCo.
STABILIZERS: tuple[str, ...] = ("none", "ankle")

#: Upper bound on a goal's repetitions (guards against a typo keeping a worker busy for hours).
MAX_REPETITIONS = 1000
#: Default scale of the simulation noise (1 = the trial runner's NoiseConfig; 0 = deterministic).
DEFAULT_NOISE_SCALE = 1.0
#: Default initial gait of a worker: the central pattern generator (``gait.cpg_gait``); else
#: the path of a HOAP-2 CSV motion file.
DEFAULT_INITIAL_GAIT = "cpg"
#: Default base of a worker's own run-seed sequence (goals with use_seed = false).
DEFAULT_SEED = 0
#: Default real-time factor: 0 = simulate as fast as possible (1 = real time).
DEFAULT_REAL_TIME_FACTOR = 0.0
#: Default rate of the per-sample streams [Hz of simulated time]: enough for a live plot.
DEFAULT_PUBLISH_RATE_HZ = 25.0
#: Default rate of /joint_states alone [Hz of simulated time]: 0 = the publish_rate.
DEFAULT_JOINT_STATES_RATE_HZ = 0.0
#: Default rate of the poses on /tf [Hz of simulated time] (see the package README for the cost).
DEFAULT_TF_RATE_HZ = 5.0
#: Characters of a frame prefix (ROS names: letters, digits, _ and / as separators).
FRAME_PREFIX_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_/")


#: The stream-rate parameters (Hz of simulated time, 0 to the control rate) and what 0 means.
RATE_ZERO_MEANS = {"publish_rate": "the control rate; 0 = no per-sample streams",
                   "joint_states_rate": "0 = publish_rate",
                   "tf_rate": "0 = no poses on /tf"}


def validate_parameter(name: str, value) -> Optional[str]:
    """Reason why ``value`` is not acceptable for parameter ``name``, or None if it is fine."""
    if name == "noise":
        if not (isinstance(value, float) and math.isfinite(value) and value >= 0.0):
            return f"noise must be a finite scale >= 0 (1 = the trial runner's default noise), got {value!r}"
    elif name == "seed":
        if not (isinstance(value, int) and 0 <= value < 2 ** 63):
            return f"seed must be an integer >= 0, got {value!r}"
    elif name in RATE_ZERO_MEANS:
        if not (isinstance(value, float) and math.isfinite(value) and 0.0 <= value <= CONTROL_RATE_HZ):
            return (f"{name} must be in [0, {CONTROL_RATE_HZ:g}] Hz of simulated time "
                    f"({RATE_ZERO_MEANS[name]}), got {value!r}")
    elif name == "frame_prefix":
        if not (isinstance(value, str) and set(value) <= FRAME_PREFIX_CHARS and not value.startswith("/")
                and "//" not in value):
            return (f"frame_prefix must be empty or a relative ROS name ending in '/' "
                    f"(letters, digits, _, /), got {value!r}")
        if value and not value.endswith("/"):
            return f"frame_prefix must end in '/' (e.g. 'sim1/'), got {value!r}"
    elif name == "real_time_factor":
        if not (isinstance(value, float) and math.isfinite(value) and value >= 0.0):
            return f"real_time_factor must be >= 0 (0 = as fast as possible, 1 = real time), got {value!r}"
    elif name == "repetitions_default":
        if not (isinstance(value, int) and 1 <= value <= MAX_REPETITIONS):
            return f"repetitions_default must be an integer in [1, {MAX_REPETITIONS}], got {value!r}"
    elif name == "model":
        p = pathlib.Path(str(value)).expanduser()
        if not p.is_file():
            return f"model: no such MJCF file: {value!r}"
    elif name == "initial_gait":
        if value != "cpg" and not pathlib.Path(str(value)).expanduser().is_file():
            return f"initial_gait must be 'cpg' or the path of a HOAP-2 CSV motion file, got {value!r} (no such file)"
    elif name.startswith("cpg."):
        if not (isinstance(value, float) and math.isfinite(value)):
            return f"{name} must be a finite number, got {value!r}"
        field = name[4:]
        if field == "cycle_period" and not value >= 0.2:
            return f"cpg.cycle_period must be >= 0.2 s, got {value}"
        from . import gait as gait_mod      # here: the module imports the MuJoCo model
        if field == "hip_height" and not 0.0 < value < gait_mod.THIGH + gait_mod.SHANK:
            return (f"cpg.hip_height must be in (0, {gait_mod.THIGH + gait_mod.SHANK:.3f}) m "
                    f"(the leg length), got {value}")
        if field in ("step_length", "lateral_sway", "step_height", "sway_shape") and value < 0:
            return f"{name} must be >= 0, got {value}"
        if field == "double_support" and not 0.0 <= value < 0.5:
            return f"cpg.double_support must be in [0, 0.5), got {value}"
    return None


def frame_prefix_for(namespace: str) -> str:
    """The default frame prefix of a worker in ``namespace``: ``""`` in the root namespace,
    ``"sim1/"`` in ``/sim1`` (so the links of a pool's robots are told apart on one /tf)."""
    ns = namespace.strip("/")
    return f"{ns}/" if ns else ""


def stream_every(rate_hz: float) -> int:
    """Publish every k-th control sample for a stream at ``rate_hz`` [Hz sim time]; 0 = off."""
    if rate_hz <= 0.0:
        return 0
    return max(1, int(round(CONTROL_RATE_HZ / rate_hz)))


def on_grid(index, every: int) -> np.ndarray:
    """(N,) bool: which of a RobotStateSeries' samples (control sample ``index`` (N,)) belong on
    a stream decimated to every ``every``-th control sample (0 = the stream is off: none).
    The stream decimation as RobotStateSeries.msg states it, for the sim that fills the message
    and the recorder that reads it (no MuJoCo imported here)."""
    index = np.asarray(index)
    return (index % every == 0) if every else np.zeros(len(index), dtype=bool)


def run_seed(base: int, n: int) -> int:
    """Seed (uint32) of a node's n-th run in its own sequence: decorrelated over n and base."""
    return int(np.random.SeedSequence([int(base), int(n)]).generate_state(1)[0])
