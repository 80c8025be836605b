"""The simulator's MP4: frame k shows sim time k / fps; the video may end before the simulation.

With an audio track the MP4 ends with the shorter stream, so when the audio ends first the video stops
there and the simulation goes on; an ffmpeg failure (disk full, killed) likewise ends the video, not
the simulation.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from gesture_sim.renderer import Renderer, VideoWriter


class VideoRecorder:
    """Renders and writes a frame whenever sim time reaches the next frame's time."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, path: str | Path, fps: float,
                 audio_path: str | Path | None = None) -> None:
        self.renderer = Renderer(model, width, height)
        self.writer = VideoWriter(path, fps, width, height, audio_path=audio_path)
        self.frame_period_s = 1.0 / float(fps)
        self.stopped = False
        self.failed = False  # stopped by an ffmpeg error (not by the end of the audio track)

    @property
    def path(self) -> Path:
        return Path(self.writer.path)

    @property
    def frames_written(self) -> int:
        return int(self.writer.frames_written)

    def due(self, sim_time: float) -> bool:
        return not self.stopped and sim_time + 1e-9 >= self.frames_written * self.frame_period_s

    def append(self, data: mujoco.MjData, sim_time: float) -> str | None:
        """Write the frame for ``sim_time``; returns why the video stopped when it just did, else None."""
        try:
            taken = self.writer.append(self.renderer.render(data))
        except OSError as error:
            self.stopped = self.failed = True
            return f"video {self.path} stopped at sim time {sim_time:.3f} s: {str(error).splitlines()[0]}"
        if taken:
            return None
        self.stopped = True
        return (f"audio track ended: video {self.path} ends at sim time {sim_time:.3f} s "
                f"({self.frames_written} frames); simulation continues")

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
