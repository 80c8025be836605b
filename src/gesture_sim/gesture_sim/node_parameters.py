"""The parameters of the ``simulator`` node: its table (``simulator_node --help`` prints it) and the checks
across rows."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gesture_ros.parameters import Param, ParameterError, ParameterTable


def _check(p: Mapping[str, Any]) -> None:
    """What no single row can say: rates that agree, files that exist, an MP4 H.264 can write."""
    if p["publish_rate_hz"] > p["control_rate_hz"]:
        raise ParameterError(f"parameter 'publish_rate_hz': {p['publish_rate_hz']:g} Hz exceeds "
                             f"'control_rate_hz' ({p['control_rate_hz']:g} Hz)")
    for name in ("urdf_path", "limits_path", "audio_path"):
        if p[name] and not Path(p[name]).is_file():
            raise ParameterError(f"parameter '{name}': file {p[name]!r} does not exist")
    if p["audio_path"] and not p["video_path"]:
        raise ParameterError("parameter 'audio_path' is set but 'video_path' is empty (audio goes into the MP4)")
    if p["video_path"] and (p["width"] % 2 or p["height"] % 2):
        raise ParameterError(f"parameters 'width'/'height': expected even numbers for H.264, got "
                             f"{p['width']}x{p['height']}")


PARAMETERS = ParameterTable(
    Param("urdf_path", str, "", "the character's URDF; empty: the installed character (gesture_motion.character)"),
    Param("limits_path", str, "", "acceleration-limit YAML; empty: the character's, beside its URDF"),
    Param("control_rate_hz", float, 100.0, "servo reference updates per second of sim time", unit="Hz",
          range=(1.0, 10000.0)),
    Param("publish_rate_hz", float, 100.0, "joint_states per second of sim time (<= control_rate_hz)", unit="Hz",
          range=(0.1, 10000.0), read_only=False),
    Param("headless_fast", bool, False, "step as fast as possible, publish /clock and stamp in sim time"),
    Param("realtime_factor", float, 1.0, "sim seconds per node-clock second (real-time mode only)", unit="x",
          range=(0.01, 100.0)),
    Param("limit_policy", str, "clamp", "trajectory positions outside the limits", choices=("clamp", "reject"),
          read_only=False),
    Param("video_path", str, "", "MP4 to write (a frame per 1/video_fps of sim time); empty: no video"),
    Param("audio_path", str, "", "audio muxed into the MP4 (needs video_path); the MP4 ends with the shorter "
          "stream"),
    Param("video_fps", float, 30.0, "video frames per second of sim time", unit="Hz", range=(1.0, 240.0)),
    Param("width", int, 320, "render width (even for H.264)", unit="px", range=(16, 4096)),
    Param("height", int, 240, "render height (even for H.264)", unit="px", range=(16, 4096)),
    Param("duration_s", float, 0.0, "stop after this much sim time and finalise the MP4; 0: run until shut down",
          unit="s", range=(0.0, 1e7), read_only=False),
    Param("snapshot_dir", str, "output/snapshots", "where ~/snapshot writes PNGs (relative to the working "
          "directory)", read_only=False),
    checks=[_check],
)
