"""Evaluation videos: a frame of every simulation step, one panel per controlled vehicle, written as an MP4."""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.results.atomic import atomic_path


def ensure_runtime_dir() -> None:
    """Give SDL a runtime folder when the environment has none, before highway-env starts pygame to render.

    Without ``XDG_RUNTIME_DIR`` (a container, a batch job, ``su``) SDL prints ``error: XDG_RUNTIME_DIR is invalid
    or not set in the environment.`` on stderr and renders anyway: a line that reads like a failure of this
    program. A private folder of this process (mode 0700, removed at exit) keeps SDL quiet. An existing value is
    left alone, and so is ``SDL_VIDEODRIVER`` (its ``dummy`` driver makes highway-env render black frames).
    """
    if os.environ.get("XDG_RUNTIME_DIR"):
        return
    folder = tempfile.mkdtemp(prefix="ind_sb3-runtime-")  # created with mode 0700, as SDL expects
    os.environ["XDG_RUNTIME_DIR"] = folder
    atexit.register(shutil.rmtree, folder, ignore_errors=True)


class _FrameRecorder:
    """Collects a frame of every simulation step, one panel per controlled vehicle stacked vertically.

    Plugged into highway-env's video hook (``set_record_video_wrapper``), so the frames between two decisions are
    captured too and the video is smooth.
    """

    def __init__(self, env: HighwayMultiAgentEnv) -> None:
        ensure_runtime_dir()  # before the first render starts pygame
        self.env = env
        self.frames: list[np.ndarray] = []
        self.frames_per_sec = 15

    # Panel's own vehicle orange, the other controlled vehicles green, crashed ones darker; traffic keeps
    # highway-env's colours (blue, crashed red).
    OWN, OWN_CRASHED, OTHER, OTHER_CRASHED = (255, 140, 0), (160, 60, 0), (50, 200, 0), (20, 90, 0)

    def _capture_frame(self) -> None:
        core = self.env.core
        panels = []
        for vehicle in core.controlled_vehicles:
            for other in core.controlled_vehicles:
                own = other is vehicle
                other.color = (
                    (self.OWN_CRASHED if own else self.OTHER_CRASHED)
                    if other.crashed
                    else (self.OWN if own else self.OTHER)
                )
            core.viewer.observer_vehicle = vehicle
            panels.append(core.render())
        for other in core.controlled_vehicles:
            other.color = None
        core.viewer.observer_vehicle = None
        self.frames.append(np.concatenate(panels, axis=0))


def _write_video(frames: list[np.ndarray], path: Path, fps: int) -> None:
    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    # Even sizes for the H.264 encoder.
    height, width = (frames[0].shape[0] // 2) * 2, (frames[0].shape[1] // 2) * 2
    writer: Any
    # Encoded beside the target and renamed over it when complete, so a kill mid-encoding never leaves a truncated
    # MP4 under the final name; the temporary name keeps the suffix, from which imageio picks the format. The writer
    # is closed on an error too (imageio's own context manager leaves ffmpeg running then, and it could create the
    # temporary file after atomic_path removed it).
    with (
        atomic_path(path, suffix=path.suffix) as tmp,
        contextlib.closing(imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=1)) as writer,
    ):
        for frame in frames:
            writer.append_data(np.ascontiguousarray(frame[:height, :width]))
