"""The parameters of the ``prosody_audio`` node: its table (``prosody_node --help`` prints it) and the checks
across rows. ``prosody.*`` are the fields of :class:`prosody_audio.config.ProsodyConfig`, described by its
docstring and checked by its ``validate``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from gesture_ros.parameters import Param, ParameterError, ParameterTable
from prosody_audio.audio_io import MAX_SAMPLE_RATE, MIN_SAMPLE_RATE
from prosody_audio.config import ProsodyConfig
from prosody_audio.prosody_pipeline import DEFAULT_VAD_HANGOVER_S

SOURCES = ("file", "mic", "topic")
TOPIC_STYLES = ("plain", "ros4hri")
AUDIO_MSG_TYPES = ("AudioStamped", "AudioDataStamped")
RELIABILITIES = ("reliable", "best_effort")


def name_prosody_parameter(message: str) -> str:
    """ProsodyConfig's "ProsodyConfig.<field>: ..." -> the node parameter "parameter 'prosody.<field>': ..."."""
    return re.sub(r"ProsodyConfig\.(\w+):", r"parameter 'prosody.\1':", message)


def prosody_config(p: Mapping[str, Any]) -> ProsodyConfig:
    """The analysis settings among the node's parameter values (the ``prosody.*`` ones)."""
    return ProsodyConfig(**{f.name: p[f"prosody.{f.name}"] for f in fields(ProsodyConfig)})


def _field_descriptions() -> dict[str, str]:
    """ProsodyConfig's docstring entries ``name[, name]: text`` (continued on deeper-indented lines)."""
    descriptions: dict[str, str] = {}
    names: list[str] = []
    for line in (ProsodyConfig.__doc__ or "").splitlines():
        entry = re.match(r"^ {8}(\w+(?:, \w+)*): (.*)$", line)
        if entry:
            names = entry.group(1).split(", ")
            for name in names:
                descriptions[name] = entry.group(2)
        elif names and line.startswith(" " * 12):
            for name in names:
                descriptions[name] += " " + line.strip()
        else:
            names = []
    return descriptions


def _unit(name: str) -> str:
    for suffix, unit in (("_db_per_s", "dB/s"), ("_hz", "Hz"), ("_db", "dB"), ("_s", "s")):
        if name.endswith(suffix):
            return unit
    return ""


def _check(p: Mapping[str, Any]) -> None:
    """What depends on the source, the voice id's form, and ProsodyConfig's own checks."""
    def need(ok: bool, name: str, expected: str) -> None:
        if not ok:
            raise ParameterError.expected(name, expected, p[name])

    need(bool(p["voice_id"].strip()) and p["voice_id"].replace("_", "").isalnum(), "voice_id",
         "a non-empty name of letters, digits and '_'")
    if p["source"] == "file":
        need(bool(p["file.path"].strip()), "file.path", "the path of a WAV/FLAC file when source is 'file'")
    if p["source"] == "topic":
        need(bool(p["topic.audio_topic"].strip()), "topic.audio_topic", "a topic name")
    try:
        prosody_config(p).validate()
    except (ValueError, TypeError) as error:
        raise ParameterError(name_prosody_parameter(str(error))) from error


_FIELDS = _field_descriptions()
PARAMETERS = ParameterTable(
    Param("source", str, "file", "audio input: a WAV/FLAC file, a microphone (PortAudio) or raw PCM messages",
          choices=SOURCES),
    Param("voice_id", str, "voice_0", "header.frame_id of every message, and <id> of the ros4hri topic names"),
    Param("topic_style", str, "plain", "plain: the *_topic names (relative, remappable); ros4hri: "
          "/humans/voices/<voice_id>/{syllables,pitch,intensity,is_speaking,emphasis}", choices=TOPIC_STYLES),
    Param("syllables_topic", str, "syllables", "SyllableProsody, one per syllable (plain style)"),
    Param("pitch_topic", str, "pitch", "Float32 per 10 ms frame, Hz, NaN when unvoiced (plain style)"),
    Param("intensity_topic", str, "intensity", "Float32 per 10 ms frame, dB (plain style)"),
    Param("voice_activity_topic", str, "voice_activity", "Bool on every change, latched (plain style)"),
    Param("publish_frames", bool, False, "publish per-frame pitch and intensity (100 messages/s each)"),
    Param("publish_voice_activity", bool, True, "publish voice activity"),
    Param("emphasis_topic", str, "emphasis", "Header at each onset of a loud syllable (plain style)"),
    Param("publish_emphasis", bool, True, "publish emphasis onsets"),
    Param("calibration_syllables", int, 20, "speaker normalisation: syllables before normalization_calibrated",
          range=(1, 100_000)),
    Param("vad_hangover_s", float, DEFAULT_VAD_HANGOVER_S,
          "voice activity stays on this long after the last voiced frame", unit="s", range=(0.0, 60.0)),
    Param("exit_when_done", bool, False, "file source: exit after the last syllable (else stay idle)",
          read_only=False),
    Param("file.path", str, "", "the audio file; required when source is file"),
    Param("file.realtime", bool, True, "paced by the node clock (sim time too); false: as fast as possible"),
    Param("file.loop", bool, False, "repeat the file forever (audio time keeps increasing)"),
    Param("file.start_delay_s", float, 0.0, "wait this long (node clock) before the first sample", unit="s",
          range=(0.0, 3600.0), read_only=False),
    Param("file.wait_for_subscribers", int, 0, "and until this many subscribers are on the syllables topic",
          range=(0, 1000), read_only=False),
    Param("file.chunk_ms", float, 10.0, "chunk pushed into the analysis", unit="ms", range=(1.0, 1000.0)),
    Param("mic.device", (str, int), "", "input device: a name (or unique part of it) or an index; '' = default"),
    Param("mic.sample_rate", int, 16000, "capture sample rate", unit="Hz", range=(MIN_SAMPLE_RATE, MAX_SAMPLE_RATE)),
    Param("mic.block_ms", float, 10.0, "PortAudio block; overruns are filled with silence and logged", unit="ms",
          range=(1.0, 1000.0)),
    Param("mic.channels", int, 1, "captured channels, mixed down to mono", range=(1, 32)),
    Param("topic.audio_topic", str, "audio", "audio input topic"),
    Param("topic.audio_msg_type", str, "AudioStamped", "AudioStamped (format inside) or AudioDataStamped "
          "(+ AudioInfo on topic.audio_info_topic)", choices=AUDIO_MSG_TYPES),
    Param("topic.audio_info_topic", str, "audio_info", "AudioInfo, only for AudioDataStamped"),
    Param("topic.depth", int, 100, "subscription depth", range=(1, 100_000)),
    Param("topic.reliability", str, "reliable", "best_effort also matches sensor-data publishers",
          choices=RELIABILITIES),
    *(Param(f"prosody.{field.name}", type(field.default), field.default,
            _FIELDS.get(field.name, "see prosody_audio.config.ProsodyConfig"), unit=_unit(field.name))
      for field in fields(ProsodyConfig)),
    checks=[_check],
)
