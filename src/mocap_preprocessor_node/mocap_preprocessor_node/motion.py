"""Format-neutral motion capture container shared by the BVH and MVNX importers."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Motion:
    """Per-frame global segment orientations and positions of one recording.

    Shapes: S segments, T frames.

    segment_names : tuple[str, ...] (S,)  names as written in the file
    parents : tuple[int, ...] (S,)         index of the parent segment, -1 for the root
    frame_rate : float                     frames per second
    quats : np.ndarray (T, S, 4)           segment-to-world rotation, scalar-last (x, y, z, w)
                                           as scipy's ``Rotation.from_quat`` expects
    positions : np.ndarray (T, S, 3)       segment origin (= proximal joint) in world units
    ref_quats : np.ndarray (S, 4)          the same in the reference pose used to define the
                                           neutral posture (BVH: all rotation channels 0;
                                           MVNX: the file's T-pose frame)
    ref_positions : np.ndarray (S, 3)      segment origins in the reference pose
    end_offsets : dict[int, np.ndarray (3,)]  for leaf segments: the End Site offset in the
                                           segment's own frame (BVH), used for bone directions
    source : str                            file path (for error messages)
    joint_angles : dict[str, np.ndarray (T, 3)]  optional per-joint angles in degrees as the file
                                           states them (MVNX ``jointAngle``); informational
    first_frame : int                      file frame index of ``quats[0]`` (after a dropped
                                           T-pose frame this is 1), so errors can name frames
    """

    segment_names: tuple
    parents: tuple
    frame_rate: float
    quats: np.ndarray
    positions: np.ndarray
    ref_quats: np.ndarray
    ref_positions: np.ndarray
    end_offsets: dict = field(default_factory=dict)
    source: str = "<memory>"
    joint_angles: dict = field(default_factory=dict)
    first_frame: int = 0

    @property
    def n_frames(self) -> int:
        return int(self.quats.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds, (T,), starting at 0."""
        return np.arange(self.n_frames) / float(self.frame_rate)

    def index(self, name: str) -> int:
        return self.segment_names.index(name)
