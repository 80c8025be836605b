"""A replay bag from a recording: ``/speech/syllables`` and ``/speech/voice_activity`` as the prosody node
would have published them.

:func:`speech_bag` analyses the samples once with the prosody node's pipeline
(:class:`prosody_audio.prosody_pipeline.ProsodyPipeline`, fed ``chunk_s`` blocks as a live source is, audio
time 0 at ROS time ``origin_ns``), and writes each syllable at the bag time its closing block was
complete plus ``delay_s`` (the node's publishing delay), and each change of its voice activity (hangover
``vad_hangover_s``, as in ``config/prosody_audio.yaml``) the same way. ``repeats`` > 1 plays the recording that many
times back to back (one recording length apart, ``seq`` counting on): a long bag of the same speech, for
replay benchmarks, without analysing the long audio again.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gesture_bag.bag_io import BagWriter, make_qos

SYLLABLES_TOPIC = "/speech/syllables"
SYLLABLE_TYPE = "gesture_interfaces/msg/SyllableProsody"
VOICE_TOPIC = "/speech/voice_activity"
VOICE_TYPE = "std_msgs/msg/Bool"


def speech_bag(samples: np.ndarray, sample_rate: int, output: str | Path, repeats: int = 1,
               origin_ns: int = 1_000 * 1_000_000_000, chunk_s: float = 0.02, delay_s: float = 0.005,
               overwrite: bool = False, vad_hangover_s: float | None = None) -> Path:
    """Write the bag (module docstring); returns its path. ``samples``: mono float audio; ``vad_hangover_s``
    None: the prosody node's default."""
    from dataclasses import replace

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Bool

    from prosody_audio.prosody_pipeline import DEFAULT_VAD_HANGOVER_S, ProsodyPipeline
    from prosody_audio.ros_conversions import syllable_message

    audio = np.asarray(samples, dtype=float)
    if audio.ndim != 1 or audio.size == 0:
        raise ValueError(f"samples: expected a non-empty mono signal, got shape {audio.shape}")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    pipeline = ProsodyPipeline(int(sample_rate), vad_hangover_s=DEFAULT_VAD_HANGOVER_S if vad_hangover_s is None
                               else vad_hangover_s)
    pipeline.timeline.add_anchor(0.0, origin_ns)
    block = max(1, round(chunk_s * sample_rate))
    found = []  # (arrival ns, stamped syllable)
    voice = []  # (arrival ns, active)
    for begin in range(0, audio.size, block):
        arrival = origin_ns + round(min(begin + block, audio.size) / sample_rate * 1e9 + delay_s * 1e9)
        heard = pipeline.push(audio[begin:begin + block])
        found += [(arrival, s) for s in heard.syllables]
        voice += [(arrival, active) for _, active in heard.voice_activity]
    end_ns = origin_ns + round(audio.size / sample_rate * 1e9)
    heard = pipeline.finish()
    found += [(end_ns + round(delay_s * 1e9), s) for s in heard.syllables]
    voice += [(end_ns + round(delay_s * 1e9), active) for _, active in heard.voice_activity]
    voice.append((end_ns + round(delay_s * 1e9), False))  # the node: no more voice after the end of the file
    changes = [(t, active) for k, (t, active) in enumerate(voice)  # the node publishes changes only
               if active != (voice[k - 1][1] if k else False)]
    period_ns = end_ns - origin_ns
    path = Path(output)
    with BagWriter(path, overwrite=overwrite) as bag:
        bag.add_topic(SYLLABLES_TOPIC, SYLLABLE_TYPE, [make_qos()])
        bag.add_topic(VOICE_TOPIC, VOICE_TYPE, [make_qos(durability="transient_local", depth=1)])
        for k in range(repeats):
            shift = k * period_ns
            records = [(arrival, 1, VOICE_TOPIC, serialize_message(Bool(data=active))) for arrival, active in changes]
            for arrival, stamped in found:
                moved = replace(stamped, seq=stamped.seq + k * len(found), start_ns=stamped.start_ns + shift,
                                end_ns=stamped.end_ns + shift, peak_ns=stamped.peak_ns + shift)
                records.append((arrival, 0, SYLLABLES_TOPIC, serialize_message(syllable_message(moved, "speech"))))
            # in time order; at one arrival the block's syllables first, then its voice change, as the node
            # publishes them
            for arrival, _, topic, data in sorted(records, key=lambda r: (r[0], r[1])):
                bag.write(topic, arrival + shift, data)
    return path
