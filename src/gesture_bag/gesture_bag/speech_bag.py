"""A replay bag from a recording: ``/speech/syllables`` as the prosody node would have published them.

:func:`speech_bag` analyses the samples once with the prosody node's pipeline
(:class:`prosody_audio.prosody_pipeline.ProsodyPipeline`, fed ``chunk_s`` blocks as a live source is, audio
time 0 at ROS time ``origin_ns``), and writes each syllable at the bag time its closing block was
complete plus ``delay_s`` (the node's publishing delay). ``repeats`` > 1 plays the recording that many
times back to back (one recording length apart, ``seq`` counting on): a long bag of the same speech, for
replay benchmarks, without analysing the long audio again.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gesture_bag.bag_io import BagWriter, make_qos

SYLLABLES_TOPIC = "/speech/syllables"
SYLLABLE_TYPE = "gesture_interfaces/msg/SyllableProsody"


def speech_bag(samples: np.ndarray, sample_rate: int, output: str | Path, repeats: int = 1,
               origin_ns: int = 1_000 * 1_000_000_000, chunk_s: float = 0.02, delay_s: float = 0.005,
               overwrite: bool = False) -> Path:
    """Write the bag (module docstring); returns its path. ``samples``: mono float audio."""
    from dataclasses import replace

    from rclpy.serialization import serialize_message

    from prosody_audio.prosody_pipeline import ProsodyPipeline
    from prosody_audio.ros_conversions import syllable_message

    audio = np.asarray(samples, dtype=float)
    if audio.ndim != 1 or audio.size == 0:
        raise ValueError(f"samples: expected a non-empty mono signal, got shape {audio.shape}")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    pipeline = ProsodyPipeline(int(sample_rate))
    pipeline.timeline.add_anchor(0.0, origin_ns)
    block = max(1, round(chunk_s * sample_rate))
    found = []  # (arrival ns, stamped syllable)
    for begin in range(0, audio.size, block):
        arrival = origin_ns + round(min(begin + block, audio.size) / sample_rate * 1e9 + delay_s * 1e9)
        found += [(arrival, s) for s in pipeline.push(audio[begin:begin + block]).syllables]
    end_ns = origin_ns + round(audio.size / sample_rate * 1e9)
    found += [(end_ns + round(delay_s * 1e9), s) for s in pipeline.finish().syllables]
    period_ns = end_ns - origin_ns
    path = Path(output)
    with BagWriter(path, overwrite=overwrite) as bag:
        bag.add_topic(SYLLABLES_TOPIC, SYLLABLE_TYPE, [make_qos()])
        for k in range(repeats):
            shift = k * period_ns
            for arrival, stamped in found:
                moved = replace(stamped, seq=stamped.seq + k * len(found), start_ns=stamped.start_ns + shift,
                                end_ns=stamped.end_ns + shift, peak_ns=stamped.peak_ns + shift)
                bag.write(SYLLABLES_TOPIC, arrival + shift, serialize_message(syllable_message(moved, "speech")))
    return path
