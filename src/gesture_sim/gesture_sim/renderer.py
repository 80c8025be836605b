"""Offscreen rendering of the character: RGB frames, PNG snapshots and MP4 video with audio.

Rendering uses MuJoCo's OpenGL renderer with whatever ``MUJOCO_GL`` selects (``egl`` on headless
machines; set before mujoco is first imported). Shadows and reflections are off for speed, and a fixed
camera frames the upper body. Only visual geoms (group 1) and the floor (group 2) are drawn; the
collision geoms (group 0) would overlap them.
"""

from __future__ import annotations

import os
from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v3 as iio
import imageio_ffmpeg
import mujoco
import numpy as np


@dataclass(frozen=True)
class CameraView:
    """A fixed orbit camera: the point looked at (world, m), distance (m) and angles (deg)."""

    lookat: tuple[float, float, float] = (0.0, 0.0, 1.2)  # chest height: head to mid-thigh in view
    distance: float = 2.0
    azimuth: float = 155.0  # camera in front of the character (which faces +x), a little to its left
    elevation: float = -8.0


class Renderer:
    """Renders ``(height, width, 3)`` uint8 frames of a model's current state from a fixed camera."""

    def __init__(
        self, model: mujoco.MjModel, width: int = 320, height: int = 240, view: CameraView | None = None
    ) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"render size must be positive, got {width}x{height}")
        # the offscreen buffer must hold the frame
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self.width, self.height = width, height
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._options = mujoco.MjvOption()
        self._options.geomgroup[:] = [0, 1, 1, 0, 0, 0]
        view = view if view is not None else CameraView()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.lookat[:] = view.lookat
        self._camera.distance = view.distance
        self._camera.azimuth = view.azimuth
        self._camera.elevation = view.elevation

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._camera, scene_option=self._options)
        return self._renderer.render()

    def snapshot(self, data: mujoco.MjData, path: str | Path) -> Path:
        """Writes the current frame as PNG (parent folders created) and returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(path, self.render(data))
        return path

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()


class VideoWriter:
    """H.264 MP4 writer (imageio-ffmpeg's bundled ffmpeg) with an optional audio track.

    With ``audio_path`` (any file ffmpeg reads, e.g. WAV) the audio is muxed as AAC and the file
    ends with the shorter of the two streams (ffmpeg ``-shortest``). When the audio is the shorter
    one, ffmpeg finalises the MP4 at the audio's end and closes its input pipe: :meth:`append` then
    returns False, :attr:`audio_ended` becomes true and later frames are dropped (the file stays
    valid, with its audio). Frames are ``(height, width, 3)`` uint8; sizes that are not multiples of
    16 are padded by ffmpeg's macro-block rule, so use even sizes.
    """

    def __init__(
        self, path: str | Path, fps: float, width: int, height: int, audio_path: str | Path | None = None
    ) -> None:
        if fps <= 0:
            raise ValueError(f"video fps must be positive, got {fps}")
        if audio_path is not None and not Path(audio_path).is_file():
            raise FileNotFoundError(f"audio track {audio_path} does not exist")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.size = (width, height)
        self.frames_written = 0  # frames handed to ffmpeg (the last few before an audio end may be cut)
        self.has_audio = audio_path is not None
        self.audio_ended = False
        self._writer: Generator[None, np.ndarray | None, None] | None = imageio_ffmpeg.write_frames(
            str(self.path), self.size, fps=fps, codec="libx264", quality=7, macro_block_size=8,
            audio_path=None if audio_path is None else str(audio_path),
            audio_codec=None if audio_path is None else "aac",
            output_params=["-shortest"] if audio_path is not None else None,
        )
        self._writer.send(None)  # start ffmpeg

    def append(self, frame: np.ndarray) -> bool:
        """Sends one frame to ffmpeg; False (frame dropped) once the audio track has ended the file.

        OSError if ffmpeg failed for any other reason (the video has no audio, or the file was
        never started).
        """
        if frame.shape != (self.size[1], self.size[0], 3):
            raise ValueError(f"frame shape {frame.shape} does not match video size {self.size[0]}x{self.size[1]}")
        if self.audio_ended:
            return False
        if self._writer is None:
            raise OSError(f"video {self.path} is closed")
        try:
            self._writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        except (OSError, StopIteration):
            # -shortest: ffmpeg ended the file at the audio's end and closed the pipe; the generator has
            # finished (and waited for ffmpeg), so the MP4 is complete
            self._writer = None
            if not (self.has_audio and self.frames_written > 0):
                raise
            self.audio_ended = True
            return False
        self.frames_written += 1
        return True

    def close(self) -> None:
        """Finalises the MP4 (flushes ffmpeg); safe to call twice."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()
