"""Stand-in for OpenCV, for the authors' scripts only: they write a video of their per-step
figures at the end of a run, which a trial does not need. Reading a frame gives a 1 x 1
black image and writing one does nothing."""

from __future__ import annotations

import numpy as np


def imread(path: str) -> np.ndarray:
    return np.zeros((1, 1, 3), dtype=np.uint8)


def VideoWriter_fourcc(*code: str) -> int:  # noqa: N802 - OpenCV's name
    return 0


class VideoWriter:
    def __init__(self, *args: object) -> None:
        pass

    def write(self, frame: object) -> None:
        pass

    def release(self) -> None:
        pass


def destroyAllWindows() -> None:  # noqa: N802 - OpenCV's name
    pass
