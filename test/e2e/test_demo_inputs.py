"""The demo's inputs: its own utterance, a user's recording, and a recorded bag moved to the present."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from gesture_bringup import demo


def test_utterance_is_deterministic_speech_with_pauses_and_a_silent_tail() -> None:
    pytest.importorskip("gesture_model.synthetic.speech")
    from gesture_bringup.make_utterance import make_utterance
    from gesture_model.synthetic.speech import SpeechSynthesisError

    try:
        first, rate = make_utterance(2, tail_s=1.0)
    except SpeechSynthesisError as error:
        pytest.skip(f"espeak-ng unavailable: {error}")
    second, _ = make_utterance(2, tail_s=1.0)
    assert np.array_equal(first, second)
    assert 3.0 < first.size / rate < 12.0
    tail = first[-rate:]
    assert np.sqrt(np.mean(tail**2)) < 0.01 < np.sqrt(np.mean(first[: first.size // 2] ** 2))
    with pytest.raises(ValueError, match="n_phrases"):
        make_utterance(0)


def test_user_recording_is_mixed_to_mono_and_gets_the_tail(tmp_path: Path) -> None:
    stereo = np.stack([np.full(8000, 0.25), np.full(8000, -0.25) + 0.5], axis=1)
    source = tmp_path / "user.flac"
    sf.write(source, stereo, 16000)
    duration = demo.prepare_wav(source, tmp_path / "speech.wav")
    samples, rate = sf.read(tmp_path / "speech.wav")
    assert rate == 16000 and samples.ndim == 1
    assert duration == pytest.approx(0.5 + demo.TAIL_S)
    assert samples[:8000] == pytest.approx(0.25, abs=1e-4) and not samples[8000:].any()


def test_unreadable_recording_is_refused_with_its_name(tmp_path: Path) -> None:
    bad = tmp_path / "notes.wav"
    bad.write_text("not audio")
    with pytest.raises(demo.DemoError, match=r"notes\.wav"):
        demo.prepare_wav(bad, tmp_path / "speech.wav")


def test_replayed_bag_has_every_time_shifted_by_the_same_amount(tmp_path: Path) -> None:
    from gesture_bag.bag_io import BagWriter, MessageTypes
    from gesture_bringup.run_analysis import load_run

    types = MessageTypes()
    syllable = types.typestore.types["gesture_interfaces/msg/SyllableProsody"]
    header = types.typestore.types["std_msgs/msg/Header"]
    stamp = types.typestore.types["builtin_interfaces/msg/Time"]
    source = tmp_path / "recorded"
    ends = [100.25, 100.75]
    with BagWriter(source, "mcap", types=types) as writer:
        writer.add_topic("/speech/syllables", "gesture_interfaces/msg/SyllableProsody")
        for seq, end in enumerate(ends):
            def t(seconds: float) -> object:
                return stamp(sec=int(seconds), nanosec=round((seconds % 1) * 1e9))

            message = syllable(header=header(stamp=t(end), frame_id="voice_0"), seq=seq, start=t(end - 0.2),
                               end=t(end), peak=t(end - 0.1), mean_f0_hz=120.0, mean_df0_dt_hz_per_s=0.0,
                               mean_intensity_db=60.0, voiced_fraction=1.0, normalized_f0=0.0,
                               normalized_df0_dt=0.0, normalized_intensity=0.0, normalization_calibrated=False)
            writer.write("/speech/syllables", round((end + 0.05) * 1e9),
                         bytes(types.typestore.serialize_cdr(message, "gesture_interfaces/msg/SyllableProsody")))
    first_at = 1_797_000_000_000_000_000
    shift = demo.restamped_syllables(source, tmp_path / "moved", first_at)
    assert shift == first_at - round(100.30 * 1e9)
    before, after = load_run(source).syllables, load_run(tmp_path / "moved").syllables
    assert after.receive_ns.min() == first_at
    for name in ("start_ns", "end_ns", "peak_ns", "receive_ns"):
        assert (getattr(after, name) - getattr(before, name) == shift).all(), name
    assert after.seq.tolist() == [0, 1]


def test_bag_without_syllables_is_refused_with_what_it_has(tmp_path: Path) -> None:
    from gesture_bag.bag_io import BagError, BagWriter

    empty = tmp_path / "no_speech"
    with BagWriter(empty, "mcap") as writer:
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    with pytest.raises(BagError, match=r"no /speech/syllables messages.*'/joint_states'"):
        demo.restamped_syllables(empty, tmp_path / "out", 0)


class _Sounddevice:
    """The part of sounddevice the microphone check uses: a machine with these devices."""

    def __init__(self, devices: list[dict[str, object]], rejects: bool = False) -> None:
        self.devices = devices
        self.rejects = rejects

    def query_devices(self) -> list[dict[str, object]]:
        return self.devices

    def check_input_settings(self, **settings: object) -> None:
        if self.rejects:
            raise ValueError("Invalid sample rate [PaErrorCode -9997]")


@pytest.mark.parametrize(("devices", "rejects", "cause"), [
    ([{"name": "HDMI 0", "max_input_channels": 0}], False, "no audio input device found"),
    ([{"name": "USB Mic", "max_input_channels": 1}], True, "Invalid sample rate"),
])
def test_mic_without_a_usable_device_fails_before_any_node_starts(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path,
    devices: list[dict[str, object]], rejects: bool, cause: str,
) -> None:
    import prosody_audio.audio_sources as audio_sources

    monkeypatch.setattr(audio_sources, "load_sounddevice", lambda: _Sounddevice(devices, rejects))
    assert demo.main(["--mic", "-o", str(tmp_path / "out")]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("[demo] error: --mic: ") and cause in last
    assert not (tmp_path / "out" / "nodes.log").exists()  # the graph never started


def test_mic_check_names_the_device_it_will_use(monkeypatch: pytest.MonkeyPatch) -> None:
    import prosody_audio.audio_sources as audio_sources

    monkeypatch.setattr(audio_sources, "load_sounddevice",
                        lambda: _Sounddevice([{"name": "USB Mic", "max_input_channels": 1}]))
    assert demo.check_microphone() == "default input"
