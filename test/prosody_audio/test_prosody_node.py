"""The prosody_audio node over DDS: file input, topic input with bad messages, parameters, service."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import rclpy
import soundfile
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from scipy.signal import resample_poly
from std_msgs.msg import Bool, Float32
from std_srvs.srv import Trigger

from gesture_interfaces.msg import AudioDataStamped, AudioInfo, AudioStamped, SyllableProsody
from prosody_audio import prosody_node
from prosody_audio.audio_io import encode_pcm, load_audio
from prosody_audio.prosody_node import ProsodyNode
from ros_test_utils import answer, check_parameter_sets, spin_until, start_node, stop_node, wait_exit

pytestmark = pytest.mark.ros

VOWELS = {"aa", "ae", "ah", "ao", "aw", "ax", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw"}
NS = 1_000_000_000


def spin_until_quiet(executor: SingleThreadedExecutor, count: Callable[[], int], quiet_s: float,
                     timeout_s: float) -> None:
    """Spin until ``count()`` has not changed for ``quiet_s`` (or ``timeout_s`` passed): the output has drained."""
    deadline = time.monotonic() + timeout_s
    last, changed_at = count(), time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - changed_at < quiet_s:
        executor.spin_once(timeout_sec=0.01)
        if count() != last:
            last, changed_at = count(), time.monotonic()


def vowel_count(label_path: Path) -> int:
    phones = [line.split()[2].split("-")[1].split("+")[0] for line in label_path.read_text().splitlines() if line]
    return sum(phone in VOWELS for phone in phones)


def stamp_s(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Listener:
    """A node that records everything the prosody node publishes."""

    def __init__(self, context: Context, prefix: str = "") -> None:
        self.node = Node("prosody_test_listener", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.syllables: list[SyllableProsody] = []
        self.pitch: list[float] = []
        self.intensity: list[float] = []
        self.voice: list[bool] = []
        self.node.create_subscription(SyllableProsody, f"{prefix}syllables", self.syllables.append, qos)
        self.node.create_subscription(Float32, f"{prefix}pitch", lambda m: self.pitch.append(m.data), qos)
        self.node.create_subscription(Float32, f"{prefix}intensity", lambda m: self.intensity.append(m.data), qos)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched.durability = rclpy.qos.DurabilityPolicy.TRANSIENT_LOCAL
        self.node.create_subscription(Bool, f"{prefix}voice_activity", lambda m: self.voice.append(m.data), latched)


def make_node(context: Context, **params: Any) -> ProsodyNode:
    overrides = [Parameter(name, value=value) for name, value in params.items()]
    return ProsodyNode(context=context, parameter_overrides=overrides)


@pytest.mark.slow
def test_file_as_fast_as_possible(rclpy_context: Context, speech_dir: Path) -> None:
    wav = speech_dir / "arctic_a0009.wav"
    listener = Listener(rclpy_context)
    node = make_node(
        rclpy_context, **{"file.path": str(wav), "file.realtime": False, "file.wait_for_subscribers": 1,
                    "calibration_syllables": 5, "publish_frames": True}
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(listener.node)
    start_s = node.get_clock().now().nanoseconds / NS
    assert spin_until(executor, lambda: node.done, 60.0)
    duration_s = load_audio(wav)[0].size / 16000
    frames = round(duration_s * 100)
    spin_until(
        executor,
        lambda: min(len(listener.pitch), len(listener.intensity)) >= frames and listener.voice[-1:] == [False],
        20.0,
    )

    syllables = listener.syllables
    vowels = vowel_count(speech_dir / "arctic_a0009_phone.lab")
    assert 0.7 * vowels <= len(syllables) <= 1.3 * vowels, (len(syllables), vowels)
    assert [m.seq for m in syllables] == list(range(len(syllables)))
    for m in syllables:
        assert m.header.frame_id == "voice_0"
        assert stamp_s(m.header.stamp) == stamp_s(m.end)
        assert stamp_s(m.start) <= stamp_s(m.peak) <= stamp_s(m.end)
        assert 0.0 <= m.voiced_fraction <= 1.0
    ends = [stamp_s(m.end) for m in syllables]
    starts = [stamp_s(m.start) for m in syllables]
    assert all(e <= s + 1e-9 for e, s in zip(ends, starts[1:], strict=False))
    # audio t=0 is the node clock when the file started: all syllables within the file's span from then
    assert start_s - 0.5 <= starts[0] and ends[-1] <= start_s + duration_s + 5.0
    calibrated = [m for m in syllables if m.normalization_calibrated]
    assert len(calibrated) >= len(syllables) - 5
    for m in calibrated:
        assert math.isfinite(m.normalized_intensity)
        assert math.isfinite(m.normalized_f0) == math.isfinite(m.mean_f0_hz)
    assert len(listener.pitch) == len(listener.intensity) == frames
    voiced_pitch = [p for p in listener.pitch if math.isfinite(p)]
    assert voiced_pitch and 60.0 < float(np.median(voiced_pitch)) < 250.0  # a male voice
    assert listener.voice[0] is True and listener.voice[-1] is False
    node.destroy_node()


@pytest.mark.slow
def test_real_time_file_follows_sim_time(rclpy_context: Context, speech_dir: Path) -> None:
    """use_sim_time: audio time runs on /clock, so 3.1 s of audio take 3.1 s of *simulated* time.

    Checked in sim time, not wall time: a loaded machine slows the fake clock's timer, but each tick still
    adds 50 ms, so a node on /clock finishes after start delay + audio of sim time whatever the wall took,
    while a node on the wall clock would need 3.1 wall seconds, i.e. about 30 s of this 10x sim time."""
    listener = Listener(rclpy_context)
    clock_node = Node("fake_clock", context=rclpy_context)
    clock_pub = clock_node.create_publisher(Clock, "/clock", 10)
    sim_ns = [1000 * NS]

    def tick() -> None:
        sim_ns[0] += 50_000_000  # 50 ms of simulated time per 5 ms of wall time: 10x
        clock_pub.publish(Clock(clock=Time(sec=sim_ns[0] // NS, nanosec=sim_ns[0] % NS)))

    clock_node.create_timer(0.005, tick)
    node = make_node(
        rclpy_context, use_sim_time=True,
        **{"file.path": str(speech_dir / "arctic_a0009.wav"), "file.realtime": True, "file.wait_for_subscribers": 1,
           "file.start_delay_s": 1.0}
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    for n in (node, listener.node, clock_node):
        executor.add_node(n)
    assert spin_until(executor, lambda: node.done, 60.0)
    done_ns = sim_ns[0]
    audio_s = load_audio(speech_dir / "arctic_a0009.wav")[0].size / 16000
    assert spin_until(executor, lambda: bool(listener.syllables), 5.0)
    spin_until(executor, lambda: False, 0.3)  # the last syllables in flight (checked below if they arrive)
    # t=0 of the audio is 1 s of sim time (start delay) after the first /clock message
    assert all(1001.0 <= stamp_s(m.start) <= 1010.0 for m in listener.syllables)
    # the file starts after the start delay on /clock and ends once its audio has passed on /clock
    # (+ 1 s: the ticks handled between the node's last timer call and this check)
    origin_ns = node.playback.origin_ns
    assert origin_ns is not None and origin_ns - 1000 * NS >= 1.0 * NS
    assert audio_s <= (done_ns - origin_ns) / NS <= audio_s + 1.0, ((done_ns - origin_ns) / NS, audio_s)
    node.destroy_node()


def audio_messages(samples: np.ndarray, rate: int, chunk_s: float, base_ns: int, fmt: str = "S16LE",
                   start_s: float = 0.0) -> list[AudioStamped]:
    step = round(chunk_s * rate)
    messages = []
    for first in range(0, samples.size, step):
        message = AudioStamped()
        t_ns = base_ns + round((start_s + first / rate) * NS)
        message.header.stamp = Time(sec=t_ns // NS, nanosec=t_ns % NS)
        message.info = AudioInfo(channels=1, sample_rate=rate, sample_format=fmt, bitrate=0, coding_format="raw")
        message.audio.data = encode_pcm(samples[first : first + step], fmt)
        messages.append(message)
    return messages


@pytest.mark.slow
def test_topic_input_survives_bad_messages(rclpy_context: Context, speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    listener = Listener(rclpy_context)
    talker = Node("audio_talker", context=rclpy_context)
    audio_pub = talker.create_publisher(AudioStamped, "audio", QoSProfile(depth=1000))
    reset_client = talker.create_client(Trigger, "/prosody_audio/reset_speaker")
    node = make_node(rclpy_context, source="topic", calibration_syllables=5)
    executor = SingleThreadedExecutor(context=rclpy_context)
    for n in (node, listener.node, talker):
        executor.add_node(n)
    assert spin_until(executor, lambda: audio_pub.get_subscription_count() >= 1, 20.0)

    base_ns = 500 * NS
    good = audio_messages(samples, rate, 0.1, base_ns)
    bad_format = audio_messages(samples[:1600], rate, 0.1, base_ns)[0]
    bad_format.info.sample_format = "S16BE"
    odd_bytes = audio_messages(samples[:1600], rate, 0.1, base_ns)[0]
    odd_bytes.audio.data = bytes(odd_bytes.audio.data)[:-1]
    nan_floats = audio_messages(np.full(1600, np.nan), rate, 0.1, base_ns, fmt="F32LE")[0]
    bad_rate = audio_messages(samples[:1600], rate, 0.1, base_ns)[0]
    bad_rate.info.sample_rate = 1_000_000
    sequence = [*good[:10], bad_format, odd_bytes, bad_rate, *good[10:20], *good[20:]]
    for message in sequence:
        audio_pub.publish(message)
        executor.spin_once(timeout_sec=0.001)
    # the analysis may lag the publishing on a loaded machine: the first pass is complete once it is quiet
    spin_until(executor, lambda: len(listener.syllables) >= 6, 20.0)
    spin_until_quiet(executor, lambda: len(listener.syllables), quiet_s=1.0, timeout_s=20.0)
    first_pass = len(listener.syllables)
    assert first_pass >= 6, first_pass
    assert node._dropped_messages == 3  # wrong format string, odd byte count, unsupported rate
    assert all(500.0 <= stamp_s(m.start) <= 504.0 for m in listener.syllables)

    # NaN samples (replaced by 0), then the same speech at 8 kHz: the analysis restarts, seq continues.
    audio_pub.publish(nan_floats)
    low = resample_poly(samples, 1, 2)
    for message in audio_messages(low, 8000, 0.1, base_ns, start_s=10.0):
        audio_pub.publish(message)
        executor.spin_once(timeout_sec=0.001)
    spin_until(executor, lambda: len(listener.syllables) >= first_pass + 6, 20.0)
    seqs = [m.seq for m in listener.syllables]
    assert seqs == list(range(len(seqs)))
    assert len(seqs) >= first_pass + 6
    assert any(stamp_s(m.start) >= 510.0 for m in listener.syllables)

    # still serving: the service answers
    assert reset_client.wait_for_service(timeout_sec=10.0)
    response = answer(executor, lambda: reset_client.call_async(Trigger.Request()), "~/reset_speaker")
    assert response is not None and response.success
    node.destroy_node()


@pytest.mark.slow
def test_audio_data_stamped_with_separate_info(rclpy_context: Context, speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    listener = Listener(rclpy_context)
    talker = Node("audio_talker", context=rclpy_context)
    qos = QoSProfile(depth=1000)
    data_pub = talker.create_publisher(AudioDataStamped, "mic/audio", qos)
    info_pub = talker.create_publisher(AudioInfo, "mic/audio_info", qos)
    node = make_node(
        rclpy_context, source="topic",
        **{"topic.audio_msg_type": "AudioDataStamped", "topic.audio_topic": "mic/audio",
           "topic.audio_info_topic": "mic/audio_info"}
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    for n in (node, listener.node, talker):
        executor.add_node(n)
    assert spin_until(executor, lambda: info_pub.get_subscription_count() >= 1
                      and data_pub.get_subscription_count() >= 1, 20.0)
    info_pub.publish(AudioInfo(channels=2, sample_rate=rate, sample_format="S32LE", bitrate=0, coding_format="raw"))
    assert spin_until(executor, lambda: node._audio_info is not None, 10.0)
    for message in audio_messages(samples, rate, 0.05, 0, fmt="S16LE"):
        stereo = AudioDataStamped(header=message.header)
        t = np.frombuffer(bytes(message.audio.data), "<i2") / 32768.0
        stereo.audio.data = encode_pcm(t, "S32LE", channels=2)
        data_pub.publish(stereo)
        executor.spin_once(timeout_sec=0.001)
    assert spin_until(executor, lambda: len(listener.syllables) >= 6, 20.0)
    node.destroy_node()


@pytest.mark.slow
def test_best_effort_audio_topic(rclpy_context: Context, speech_dir: Path) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    listener = Listener(rclpy_context)
    talker = Node("audio_talker", context=rclpy_context)
    sensor_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    audio_pub = talker.create_publisher(AudioStamped, "audio", sensor_qos)
    node = make_node(rclpy_context, source="topic", **{"topic.reliability": "best_effort"})
    executor = SingleThreadedExecutor(context=rclpy_context)
    for n in (node, listener.node, talker):
        executor.add_node(n)
    assert spin_until(executor, lambda: audio_pub.get_subscription_count() >= 1, 20.0)
    for message in audio_messages(samples, rate, 0.1, 0):
        audio_pub.publish(message)
        spin_until(executor, lambda: False, 0.005)
    assert spin_until(executor, lambda: len(listener.syllables) >= 6, 20.0)
    node.destroy_node()


def test_ros4hri_topic_names(rclpy_context: Context, tmp_path: Path) -> None:
    wav = tmp_path / "silence.wav"
    soundfile.write(wav, np.zeros(1600), 16000)
    node = make_node(
        rclpy_context, topic_style="ros4hri", voice_id="voice_7", publish_frames=True, **{"file.path": str(wav)}
    )
    names = {name for name, _ in node.get_topic_names_and_types()}
    assert {
        "/humans/voices/voice_7/syllables", "/humans/voices/voice_7/pitch",
        "/humans/voices/voice_7/intensity", "/humans/voices/voice_7/is_speaking",
    } <= names
    node.destroy_node()


def run_node(*ros_args: str) -> tuple[int, str]:
    """Run the node to its exit; returns (exit code, stdout and stderr together)."""
    return wait_exit(start_node("prosody_audio.prosody_node", ros_args=ros_args), timeout_s=30.0)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["-p", "source:=radio"], 2, "parameter 'source': expected one of file | mic | topic, got 'radio'"),
        (["-p", "source:=file"], 2, "parameter 'file.path': expected the path of a WAV/FLAC file"),
        (["-p", "file.path:=/nonexistent.wav"], 1, "/nonexistent.wav: no such file"),
        (["-p", "source:=mic", "-p", "mic.sample_rate:=-16000"], 2,
         "parameter 'mic.sample_rate': expected an integer in [8000, 48000] Hz, got -16000"),
        (["-p", "source:=file", "-p", "file.path:=x.wav", "-p", "prosody.pitch_floor_hz:=-1.0"], 2,
         "parameter 'prosody.pitch_floor_hz': expected > 0 Hz"),
    ],
)
def test_bad_parameters_exit_with_a_message(args: list[str], code: int, message: str) -> None:
    returncode, output = run_node(*args)
    assert returncode == code, output
    assert message in output
    assert "Traceback" not in output


@pytest.mark.slow
def test_no_microphone_exits_cleanly() -> None:
    returncode, output = run_node("-p", "source:=mic")
    try:
        import sounddevice

        has_input = any(int(d["max_input_channels"]) > 0 for d in sounddevice.query_devices())
    except OSError:
        has_input = False
    if has_input:
        pytest.skip("this machine has a microphone")
    assert returncode == 1, output
    assert "Traceback" not in output
    assert "PortAudio" in output or "no audio input device" in output


class ReplayMicrophone:
    """Stands in for the sounddevice module: one input device whose stream the test drives by hand."""

    def __init__(self) -> None:
        self.callback: Callable[..., None] | None = None

    def query_devices(self) -> list[dict[str, Any]]:
        return [{"name": "Test Mic", "max_input_channels": 1}]

    def check_input_settings(self, **settings: Any) -> None:
        pass

    def InputStream(self, callback: Callable[..., None], **settings: Any) -> Any:
        self.callback = callback
        return SimpleNamespace(start=lambda: None, stop=lambda: None, close=lambda: None)


@pytest.mark.slow
def test_microphone_input_with_an_overrun(
    rclpy_context: Context, speech_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    samples, rate = load_audio(speech_dir / "arctic_a0009.wav")
    backend = ReplayMicrophone()
    real_source = prosody_node.MicrophoneSource
    monkeypatch.setattr(
        prosody_node, "MicrophoneSource", lambda **kwargs: real_source(**kwargs, backend=backend)
    )
    listener = Listener(rclpy_context)
    node = make_node(rclpy_context, source="mic", **{"mic.device": "test", "mic.sample_rate": rate})
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(listener.node)
    assert spin_until(executor, lambda: node.syllable_pub.get_subscription_count() >= 1, 20.0)
    assert backend.callback is not None
    block = rate // 100
    blocks = [samples[i : i + block].astype(np.float32)[:, None] for i in range(0, samples.size - block, block)]
    blocks += [np.zeros((block, 1), np.float32)] * 50  # a pause closes the last syllable
    captured_at = node.get_clock().now().nanoseconds / NS
    for k, data in enumerate(blocks):
        overflow = k == 150  # 20 ms lost just before block 150 (its ADC time is 2 blocks late)
        adc_time = 10.0 + (k + (2 if k >= 150 else 0)) * 0.01
        backend.callback(data, block, SimpleNamespace(inputBufferAdcTime=adc_time),
                         SimpleNamespace(input_overflow=overflow))
    assert spin_until(executor, lambda: len(listener.syllables) >= 8, 30.0)
    spin_until(executor, lambda: False, 0.3)
    assert node.microphone.overflow_count == 1 and node.microphone.gap_samples == 2 * block
    seqs = [m.seq for m in listener.syllables]
    assert seqs == list(range(len(seqs)))
    # audio t=0 maps to the node clock at the first read minus the audio read then: before capture ended
    assert all(captured_at - 5.0 <= stamp_s(m.start) <= captured_at + 1.0 for m in listener.syllables)
    node.destroy_node()


def test_parameter_sets_are_checked_and_the_node_keeps_serving(rclpy_context: Context) -> None:
    peer = Node("prosody_parameter_client", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(peer)
    reset = peer.create_client(Trigger, "/prosody_audio/reset_speaker")
    node = start_node("prosody_audio.prosody_node", "source:=topic", "file.pth:=speech.wav")
    try:
        check_parameter_sets(executor, peer, "prosody_audio", refused=[
            ("file.start_delay_s", -1.0, "out of range"),
            ("file.start_delay_s", "soon", "got a string 'soon'"),
            ("file.wait_for_subscribers", 2.5, "Wrong parameter type"),  # rclpy's static typing of an integer
            ("source", "radio", "read-only"),
            ("file.pth", "speech.wav", "file.pth"),
        ], accepted=("file.start_delay_s", 0.5))
        assert reset.wait_for_service(timeout_sec=20.0)
        response = answer(executor, lambda: reset.call_async(Trigger.Request()), "~/reset_speaker after the sets")
        assert response.message == "no audio yet: nothing to reset"
    finally:
        code, output = stop_node(node)
        executor.shutdown()
        peer.destroy_node()
    assert code == 0, output
    assert "unknown parameter 'file.pth' (value 'speech.wav') ignored; did you mean 'file.path'?" in output
