"""The one exception type of the package: every bad-input problem names file, frame and step."""
from __future__ import annotations


class MocapError(ValueError):
    """A recording or robot gait that cannot be turned into a human reference.

    Attributes
    ----------
    file : str or None   the input file (or ``"<robot gait>"``, ``"<default reference>"``)
    frame : int or None  0-based frame index in the file's MOTION / frames section, when known
    step : str           pipeline step: ``import``, ``retarget``, ``segment``, ``dtw``,
                         ``symmetry``, ``fourier``, ``length``, ``robot_gait``
    """

    def __init__(self, message: str, *, file: str | None = None, frame: int | None = None,
                 step: str = "import"):
        self.file = None if file is None else str(file)
        self.frame = frame
        self.step = step
        self.detail = message
        where = [f"step '{step}'"]
        if self.file is not None:
            where.append(f"file '{self.file}'")
        if frame is not None:
            where.append(f"frame {frame}")
        super().__init__(f"[{', '.join(where)}] {message}")
