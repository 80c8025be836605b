"""Drawing a section-7.5 comparison: labelled tiles of the character in one grid, as an MP4 with the speech on
its audio track and as a PNG strip (one row per condition, one column per chosen time).

The character is the MuJoCo humanoid of :mod:`gesture_sim`, posed by kinematics alone (no servo lag: each
tile shows exactly the joint angles it was given) and drawn by :class:`gesture_sim.renderer.Renderer`; the
video goes through :class:`gesture_sim.renderer.VideoWriter`. Labels are drawn with DejaVu Sans (shipped
with matplotlib), which has the Greek letters of α_t and γ_t.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from types import TracebackType

import numpy as np
import soundfile as sf
from PIL import Image, ImageDraw, ImageFont

from gesture_motion.character import default_urdf_path, load_rest_pose
from gesture_sim.model import HumanoidModel
from gesture_sim.renderer import CameraView, Renderer, VideoWriter

BACKGROUND = (32, 32, 32)
TEXT = (255, 255, 255)
#: the upper body a little larger than the simulator's default view, with room for hands raised overhead
#: above the label band (the view spans about 0.55-2.15 m in height at the character)
COMPARE_VIEW = CameraView(lookat=(0.0, 0.0, 1.35), distance=1.9, azimuth=160.0, elevation=-5.0)


@cache
def label_font(size: int) -> ImageFont.FreeTypeFont:
    from matplotlib import font_manager

    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)


def band_height(tile_height: int) -> int:
    """Height of a tile's label band: a twelfth of the tile, at least 10 pixels."""
    return max(10, tile_height // 12)


def label_band(text: str, width: int, height: int) -> np.ndarray:
    """(height, width, 3) uint8: ``text`` in white on dark grey, left-aligned and centred vertically."""
    image = Image.new("RGB", (width, height), BACKGROUND)
    font = label_font(max(6, round(0.75 * height)))
    draw = ImageDraw.Draw(image)
    top = (height - (font.getbbox("Ag")[3] - font.getbbox("Ag")[1])) / 2 - font.getbbox("Ag")[1]
    draw.text((max(2, height // 4), top), text, font=font, fill=TEXT)
    return np.asarray(image)


def grid_shape(n_tiles: int, columns: int) -> tuple[int, int]:
    """(rows, columns) of a grid of ``n_tiles`` with at most ``columns`` per row."""
    columns = max(1, min(columns, n_tiles))
    return math.ceil(n_tiles / columns), columns


def compose_grid(tiles: Sequence[np.ndarray], columns: int) -> np.ndarray:
    """Tiles of one size, row by row; an empty cell of the last row stays dark."""
    rows, columns = grid_shape(len(tiles), columns)
    height, width, _ = tiles[0].shape
    frame = np.empty((rows * height, columns * width, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        frame[r * height:(r + 1) * height, c * width:(c + 1) * width] = tile
    return frame


class PoseRenderer:
    """Frames of the character at given joint angles (ordered like ``joint_names``; the character's other
    joints stay at its rest pose)."""

    def __init__(self, joint_names: Sequence[str], width: int, height: int, view: CameraView | None = None) -> None:
        self.humanoid = HumanoidModel(default_urdf_path(), initial_pose=load_rest_pose())
        names = self.humanoid.joint_names
        unknown = [name for name in joint_names if name not in names]
        if unknown:
            raise ValueError(f"joints {unknown} are not joints of the character {default_urdf_path()}")
        self._columns = np.array([names.index(name) for name in joint_names], dtype=int)
        self._pose = self.humanoid.positions()
        self.renderer = Renderer(self.humanoid.model, width, height, view if view is not None else COMPARE_VIEW)

    def render(self, positions: np.ndarray) -> np.ndarray:
        pose = self._pose.copy()
        pose[self._columns] = positions
        self.humanoid.set_pose(pose)
        return self.renderer.render(self.humanoid.data)

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> PoseRenderer:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()


def clip_audio(wav_path: str | Path, start_s: float, duration_s: float, out_path: str | Path) -> Path:
    """Write ``duration_s`` of ``wav_path`` from ``start_s`` on (its channels and rate kept) to ``out_path``,
    padded with silence where the recording does not reach (before 0 or after its end)."""
    info = sf.info(str(wav_path))
    rate = int(info.samplerate)
    first = round(start_s * rate)
    n = round(duration_s * rate)
    samples = np.zeros((n, info.channels), dtype=np.float32)
    lo, hi = max(first, 0), min(first + n, info.frames)
    if hi > lo:
        read, _ = sf.read(str(wav_path), start=lo, stop=hi, dtype="float32", always_2d=True)
        samples[lo - first:lo - first + read.shape[0]] = read
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(out), samples, rate, subtype="PCM_16")
    return out


def render_comparison(video_path: str | Path, trajectories: Sequence[np.ndarray], labels: Sequence[str],
                      joint_names: Sequence[str], fps: float, width: int, height: int, columns: int = 3,
                      audio_path: str | Path | None = None, keep_frames: Sequence[int] = (),
                      view: CameraView | None = None) -> tuple[int, list[list[np.ndarray]]]:
    """Write the grid video of ``trajectories`` (one (F, J) array of joint angles per tile, F frames at ``fps``),
    each tile ``width`` x ``height`` under its label. Returns the number of frames written and, for each index
    of ``keep_frames``, that frame's tiles without their labels (for :func:`strip_image`)."""
    if len(trajectories) != len(labels) or not trajectories:
        raise ValueError(f"need one label per trajectory, got {len(trajectories)} trajectories, {len(labels)} labels")
    n_frames = trajectories[0].shape[0]
    if any(t.shape != (n_frames, len(joint_names)) for t in trajectories):
        raise ValueError(f"every trajectory must be ({n_frames}, {len(joint_names)}), got "
                         f"{[t.shape for t in trajectories]}")
    band = band_height(height)
    bands = [label_band(text, width, band) for text in labels]
    rows, cols = grid_shape(len(trajectories), columns)
    kept: dict[int, list[np.ndarray]] = {}
    wanted = set(keep_frames)
    with PoseRenderer(joint_names, width, height, view) as renderer, \
            VideoWriter(video_path, fps, cols * width, rows * height, audio_path) as writer:
        for i in range(n_frames):
            tiles = []
            for trajectory, label in zip(trajectories, bands, strict=True):
                tile = renderer.render(trajectory[i]).copy()
                if i in wanted:
                    kept.setdefault(i, []).append(tile.copy())  # the strip labels its rows itself
                tile[:band] = label
                tiles.append(tile)
            if not writer.append(compose_grid(tiles, columns)):
                break
        written = writer.frames_written
    return written, [kept[i] for i in keep_frames if i in kept]


def strip_image(frames: Sequence[Sequence[np.ndarray]], labels: Sequence[str], times_s: Sequence[float],
                scale: float = 0.5) -> Image.Image:
    """One row per condition (``labels``), one column per time: ``frames[k][c]`` is condition c at
    ``times_s[k]``; tiles scaled by ``scale``, a label column on the left and the times on top. Palette PNG."""
    if not frames:
        raise ValueError("strip_image: no frames")
    height, width, _ = frames[0][0].shape
    tile_w, tile_h = max(1, round(width * scale)), max(1, round(height * scale))
    font = label_font(max(8, round(tile_h / 8)))
    label_w = max(int(font.getlength(text)) for text in labels) + 12
    header = round(font.size * 1.8)
    strip = Image.new("RGB", (label_w + tile_w * len(frames), header + tile_h * len(labels)), BACKGROUND)
    draw = ImageDraw.Draw(strip)
    for k, (column, time_s) in enumerate(zip(frames, times_s, strict=True)):
        draw.text((label_w + k * tile_w + 4, header * 0.2), f"t = {time_s:.1f} s", font=font, fill=TEXT)
        for c, tile in enumerate(column):
            image = Image.fromarray(tile).resize((tile_w, tile_h), Image.Resampling.LANCZOS)
            strip.paste(image, (label_w + k * tile_w, header + c * tile_h))
    for c, text in enumerate(labels):
        draw.text((6, header + c * tile_h + tile_h / 2), text, font=font, fill=TEXT, anchor="lm")
    return strip.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
