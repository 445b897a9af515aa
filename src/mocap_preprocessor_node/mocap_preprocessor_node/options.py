"""The preprocessing options and their defaults, in one place (plain Python, no imports): the
``preprocessor`` node's parameters, the ``preprocess`` CLI, ``graph --format`` and the pipeline's
keyword defaults all take them from here. The first choice of each tuple is its default."""

#: Input formats: by file extension, or forced.
FORMATS: tuple[str, ...] = ("auto", "bvh", "mvnx")
#: DTW averaging of the cycles: the paper's tree-like averaging, or DTW barycenter averaging.
AVERAGING: tuple[str, ...] = ("tree", "dba")
#: Frame the upper-arm direction is measured in (METHOD.md: the neck).
SHOULDER_FRAMES: tuple[str, ...] = ("neck", "chest")
DEFAULT_FORMAT = FORMATS[0]
DEFAULT_AVERAGING = AVERAGING[0]
DEFAULT_SHOULDER_FRAME = SHOULDER_FRAMES[0]
#: Robot knee whose angle segments the human cycles and matches their peaks.
DEFAULT_KNEE_JOINT = "lleg_joint_4"
