"""The gesture_model node over DDS: horizons per step and per syllable, bad messages survived, silence decay,
parameter and model-file errors at start."""

from __future__ import annotations

import math
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

import ros_test_utils
from gesture_interfaces.msg import MotionHorizon, SyllableProsody
from gesture_model.model_io import ModelFileError, save_model
from gesture_model.model_node import GestureModelNode
from gesture_model.models import ContinuousCRF, RemappedGaussianHMM
from gesture_model.models.synthetic_hmm import GroundTruthHMM
from gesture_model.online_grid import OnlineGrid
from gesture_model.online_synthesis import OnlineSynthesizer
from gesture_motion.motion_parameters import MotionParameters
from gesture_ros.parameters import ParameterError

pytestmark = pytest.mark.ros

NS = 1_000_000_000
FLOOR_DB = 40.0
STEP_NS = NS / 3


@pytest.fixture(scope="module")
def small_model(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RemappedGaussianHMM]:
    xs, ys, _ = GroundTruthHMM.random(4, seed=0).sample(3, 200, seed=1)
    model = RemappedGaussianHMM(n_states=4, input_context=2, n_iter=10).fit(xs, ys)
    path = save_model(model, tmp_path_factory.mktemp("model") / "small.npz",
                      settings={"steps_per_second": 3.0, "prosody_features": "raw", "silence_floor": FLOOR_DB,
                                "reading": "printed"})
    return path, model


def start_node(*params: str) -> subprocess.Popen[str]:
    return ros_test_utils.start_node("gesture_model.model_node", *params)


def to_time(ns: int) -> Time:
    return Time(sec=ns // NS, nanosec=ns % NS)


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS + stamp.nanosec


def as_array(rows: list[MotionParameters]) -> np.ndarray:
    return np.array([[getattr(r, name) for name in MotionParameters.ARRAY_ORDER] for r in rows])


class Peer:
    """Publishes syllables and records horizons (arrival wall time too)."""

    def __init__(self, context: Context) -> None:
        self.node = Node("model_node_test_peer", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.horizons: list[tuple[float, MotionHorizon]] = []
        self.node.create_subscription(MotionHorizon, "horizon", lambda m: self.horizons.append((time.monotonic(), m)),
                                      qos)
        self.publisher = self.node.create_publisher(SyllableProsody, "syllables", qos)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def spin_until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        return ros_test_utils.spin_until(self.executor, condition, timeout_s)

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def syllable(self, seq: int, start_ns: int, end_ns: int, f0: float = 150.0, intensity: float = 70.0,
                 slope: float = 20.0) -> None:
        message = SyllableProsody()
        message.header.stamp = to_time(end_ns)
        message.seq = seq
        message.start, message.end, message.peak = to_time(start_ns), to_time(end_ns), to_time((start_ns + end_ns) // 2)
        message.mean_f0_hz, message.mean_df0_dt_hz_per_s = f0, slope
        message.mean_intensity_db, message.voiced_fraction = intensity, 1.0
        self.publisher.publish(message)


@pytest.mark.slow
def test_node_serves_horizons_survives_bad_syllables_and_decays_in_silence(
    rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM]
) -> None:
    path, model = small_model
    node = start_node(f"model_path:={path}", "horizon_steps:=6", "lateness_s:=0.6", "silence_timeout_s:=1.0",
                      "warn_interval_s:=0.0")
    peer = Peer(rclpy_context)
    try:
        assert peer.spin_until(lambda: len(peer.horizons) >= 2, 60.0), "no horizon from the node"  # start-up bound
        assert peer.spin_until(lambda: peer.node.count_subscribers("syllables") > 0, 5.0)
        peer.horizons.clear()

        good, bad = [], []
        rng = np.random.default_rng(0)
        end = peer.now_ns()
        for seq in range(16):
            start = end
            end = start + int(0.25 * NS)
            peer.spin_until(lambda end=end: peer.now_ns() >= end, 1.0)
            peer.syllable(seq, start, end, f0=float(rng.uniform(120, 200)), intensity=float(rng.uniform(60, 75)))
            good.append(seq)
            if seq == 4:  # NaN intensity
                peer.syllable(100, end, end + NS // 10, intensity=math.nan)
                bad.append(100)
            if seq == 6:  # absurd pitch
                peer.syllable(101, end, end + NS // 10, f0=5000.0)
                bad.append(101)
            if seq == 8:  # older than the previous syllable
                peer.syllable(102, end - 4 * NS, end - 4 * NS + NS // 10)
                bad.append(102)
            if seq == 10:  # out of order: overlaps the previous syllable
                peer.syllable(103, start, end)
                bad.append(103)
            if seq == 12:  # ends before it starts
                peer.syllable(104, end + NS // 10, end)
                bad.append(104)
        speech_end = end
        peer.spin_until(lambda: any(m.last_syllable_seq == good[-1] for _, m in peer.horizons), 10.0)
        speaking = list(peer.horizons)

        seen = {m.last_syllable_seq for _, m in speaking}
        assert set(good) <= seen, f"no horizon right after syllables {sorted(set(good) - seen)}"
        assert not seen & set(bad)
        # a horizon per syllable plus one per step: 16 syllables and 4 s at 3 steps/s
        assert len(speaking) >= 16 + 9
        for _, m in speaking:
            assert len(m.mean) == len(m.stddev) == 6
            mean, std = as_array(list(m.mean)), as_array(list(m.stddev))
            assert np.all(np.isfinite(mean)) and np.all(std >= 0) and np.all(np.isfinite(std))
            assert m.step_period.sec == 0 and abs(m.step_period.nanosec - STEP_NS) <= 1
            assert m.model_name == "small:RemappedGaussianHMM" and m.inference_mode == "alpha"
            assert m.parameter_reading == "printed"  # the model file's section-3.3 reading, for the planner's check
            # steps sit on the 1/3 s grid counted from a whole second
            assert (stamp_ns(m.first_step_stamp) % NS) / STEP_NS == pytest.approx(
                round((stamp_ns(m.first_step_stamp) % NS) / STEP_NS), abs=1e-5)
            # the first step is the open one: it began within the allowance plus one step (+ scheduling slack)
            assert 0 <= stamp_ns(m.header.stamp) - stamp_ns(m.first_step_stamp) <= 0.6 * NS + STEP_NS + 0.3 * NS
        assert not any(m.in_silence for _, m in speaking[3:])
        starts = [stamp_ns(m.first_step_stamp) for _, m in speaking]
        assert starts == sorted(starts)

        # silence: horizons keep coming, flagged, and move toward the model's resting state
        peer.horizons.clear()
        silence_start = time.monotonic()
        peer.spin_for(3.0)
        peer.spin_until(lambda: len(peer.horizons) >= 6, 7.0)  # a starved node or peer: later, not fewer
        silent = list(peer.horizons)
        listened_s = time.monotonic() - silence_start
        assert 6 <= len(silent) <= 3 * listened_s + 2, (len(silent), listened_s)  # 3 per second
        flagged = [m for _, m in silent if m.in_silence]
        assert len(flagged) >= 4 and all(m.last_syllable_seq == good[-1] for m in flagged)
        grid = OnlineGrid(FLOOR_DB, float(model.input_mean_[0]))
        rest = OnlineSynthesizer(model, grid).resting_output()
        last_speaking = as_array(list(speaking[-1][1].mean)).mean(axis=0)
        last_silent = as_array(list(flagged[-1].mean)).mean(axis=0)
        assert np.linalg.norm(last_silent - rest) < 0.5 * np.linalg.norm(last_speaking - rest)
        assert np.linalg.norm(last_silent - rest) < 0.05
        assert peer.now_ns() - speech_end > 2.5 * NS

        # late: after the last syllable, but in steps the clock has already closed
        peer.horizons.clear()
        peer.syllable(105, speech_end + NS // 2, speech_end + NS)
        peer.spin_for(1.0)
        peer.spin_until(lambda: len(peer.horizons) >= 2, 5.0)
        assert peer.horizons and all(m.last_syllable_seq == good[-1] and m.in_silence for _, m in peer.horizons)

        assert node.poll() is None, "the node died"
    finally:
        code, output = ros_test_utils.stop_node(node)
    assert code == 0, output
    assert "Traceback" not in output
    for text in ("mean_intensity_db=nan", "mean_f0_hz=5000.0", "(late)", "(out_of_order)", "negative duration"):
        assert text in output, f"no warning with {text!r}:\n{output}"


@pytest.mark.parametrize(
    ("param", "value"),
    [("inference_mode", "viterbi"), ("horizon_steps", 0), ("steps_per_second", 4.0), ("lateness_s", -1.0),
     ("horizon_steps", 2.5), ("silence_floor", 500.0), ("lateness_s", "soon")],
)
def test_bad_parameter_is_named(rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM], param: str,
                                value: object) -> None:
    path, _ = small_model
    overrides = [Parameter("model_path", value=str(path)), Parameter(param, value=value)]
    with pytest.raises(ParameterError, match=f"parameter '{param}'"):
        GestureModelNode(context=rclpy_context, parameter_overrides=overrides)


def test_bad_parameter_stops_the_process_with_status_2(small_model: tuple[Path, RemappedGaussianHMM]) -> None:
    path, _ = small_model
    node = start_node(f"model_path:={path}", "inference_mode:=viterbi")
    code, output = ros_test_utils.wait_exit(node)
    assert code == 2, output
    assert "parameter 'inference_mode'" in output and "Traceback" not in output


def test_corrupt_model_file_stops_the_node_naming_the_file(tmp_path: Path) -> None:
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04 not really a zip archive")
    node = start_node(f"model_path:={broken}")
    code, output = ros_test_utils.wait_exit(node)
    assert code == 1, output
    assert f"model file {broken}" in output and "Traceback" not in output


def test_empty_model_path_uses_the_default_model(rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM],
                                                 tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path, _ = small_model
    (tmp_path / "default.npz").write_bytes(path.read_bytes())
    monkeypatch.setenv("GESTURE_MODEL_CACHE", str(tmp_path))
    node = GestureModelNode(context=rclpy_context)
    try:
        assert node.model_path == tmp_path / "default.npz" and node.model_name == "default:RemappedGaussianHMM"
        assert node.silence_floor == FLOOR_DB
    finally:
        node.destroy_node()


def test_missing_default_model_says_how_to_build_it(rclpy_context: Context, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GESTURE_MODEL_CACHE", str(tmp_path))
    with pytest.raises(ModelFileError, match=r"python -m gesture_model\.default_model"):
        GestureModelNode(context=rclpy_context)


def test_model_without_hidden_states_is_refused(rclpy_context: Context, tmp_path: Path) -> None:
    xs, ys, _ = GroundTruthHMM.random(3, seed=0).sample(2, 60, seed=1)
    crf = save_model(ContinuousCRF(n_output_clusters=3, input_context=1, max_iterations=5).fit(xs, ys),
                     tmp_path / "crf.npz", settings={"steps_per_second": 3.0, "silence_floor": FLOOR_DB})
    with pytest.raises(ModelFileError, match="no hidden states"):
        GestureModelNode(context=rclpy_context, parameter_overrides=[Parameter("model_path", value=str(crf))])


def test_sim_time_drives_steps_and_stamps(rclpy_context: Context,
                                          small_model: tuple[Path, RemappedGaussianHMM]) -> None:
    path, _ = small_model
    node = start_node(f"model_path:={path}", "use_sim_time:=true", "horizon_steps:=3")
    peer = Peer(rclpy_context)
    clock_pub = peer.node.create_publisher(Clock, "/clock", 10)
    sim_ns = 100 * NS
    try:
        def advance(sim_seconds: float) -> None:
            nonlocal sim_ns
            for _ in range(round(sim_seconds / 0.05)):  # sim time runs 5x faster than wall time
                sim_ns += NS // 20
                clock_pub.publish(Clock(clock=to_time(sim_ns)))
                peer.spin_for(0.01)

        assert peer.spin_until(lambda: peer.node.count_subscribers("/clock") > 0, 60.0)
        assert peer.spin_until(lambda: (advance(0.5), bool(peer.horizons))[1], 60.0), "no horizon under sim time"
        peer.horizons.clear()
        first_sim = sim_ns
        advance(6.0)
        peer.syllable(7, sim_ns - NS // 4, sim_ns)
        advance(0.3)
        peer.spin_for(0.3)
        stamps = [stamp_ns(m.header.stamp) for _, m in peer.horizons]
        # stamps are sim time, and there is a horizon per sim step (3 per sim second) plus the syllable's
        assert all(first_sim <= s <= sim_ns for s in stamps)
        assert 14 <= len(stamps) <= 22, len(stamps)  # 19 steps + 1 syllable, a few ticks may merge under load
        assert any(m.last_syllable_seq == 7 for _, m in peer.horizons)
    finally:
        code, output = ros_test_utils.stop_node(node)
    assert code == 0 and "Traceback" not in output, output


def test_the_silence_is_published_when_it_begins_not_at_the_next_step(
        rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM]) -> None:
    """A planner settles when the speaker stops: the first in_silence horizon comes silence_timeout_s after
    the syllable's end, although the grid's ticks fall a sixth of a second later."""
    path, _ = small_model
    node = start_node(f"model_path:={path}", "use_sim_time:=true", "horizon_steps:=3", "silence_timeout_s:=0.5")
    peer = Peer(rclpy_context)
    clock_pub = peer.node.create_publisher(Clock, "/clock", 10)
    sim_ns = 100 * NS
    tick = NS // 100
    try:
        def advance_to(target_ns: int) -> None:
            nonlocal sim_ns
            while sim_ns < target_ns:
                sim_ns = min(sim_ns + tick, target_ns)
                clock_pub.publish(Clock(clock=to_time(sim_ns)))
                peer.spin_for(0.01)

        assert peer.spin_until(lambda: peer.node.count_subscribers("/clock") > 0, 60.0)
        assert peer.spin_until(lambda: (advance_to(sim_ns + NS // 2), bool(peer.horizons))[1], 60.0)
        advance_to(sim_ns + 2 * NS)
        last_tick = max(stamp_ns(m.header.stamp) for _, m in peer.horizons)  # the grid's ticks: its phase
        for seq in (1, 2, 3):
            # the syllable ends so that its silence begins half-way between two ticks
            onset = last_tick + int(np.ceil((sim_ns + NS - last_tick) / STEP_NS)) * int(STEP_NS) + int(STEP_NS / 2)
            end = onset - NS // 2
            advance_to(end)
            peer.horizons.clear()
            peer.syllable(seq, end - NS // 4, end)
            assert peer.spin_until(lambda seq=seq: any(m.last_syllable_seq == seq for _, m in peer.horizons), 5.0)
            advance_to(onset + NS // 3)
            silent = [stamp_ns(m.header.stamp) for _, m in peer.horizons if m.in_silence and m.last_syllable_seq == seq]
            assert silent and 0 <= silent[0] - onset <= 0.05 * NS, (seq, [(s - onset) / NS for s in silent])
    finally:
        code, output = ros_test_utils.stop_node(node)
    assert code == 0 and "Traceback" not in output, output


def test_the_voice_stopping_publishes_the_silence_before_the_syllable_timeout(
        rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM]) -> None:
    """With the prosody node's voice activity heard, a pause is a silence as soon as the voice stops (here
    with a 5 s syllable timeout that would otherwise hold it off), and the voice coming back is speech."""
    from rclpy.qos import DurabilityPolicy
    from std_msgs.msg import Bool

    path, _ = small_model
    node = start_node(f"model_path:={path}", "use_sim_time:=true", "horizon_steps:=3", "silence_timeout_s:=5.0")
    peer = Peer(rclpy_context)
    clock_pub = peer.node.create_publisher(Clock, "/clock", 10)
    voice_pub = peer.node.create_publisher(Bool, "voice_activity", QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    sim_ns = 100 * NS
    try:
        def advance_to(target_ns: int) -> None:
            nonlocal sim_ns
            while sim_ns < target_ns:
                sim_ns = min(sim_ns + NS // 100, target_ns)
                clock_pub.publish(Clock(clock=to_time(sim_ns)))
                peer.spin_for(0.01)

        assert peer.spin_until(lambda: peer.node.count_subscribers("/clock") > 0, 60.0)
        assert peer.spin_until(lambda: peer.node.count_subscribers("voice_activity") > 0, 60.0)
        assert peer.spin_until(lambda: (advance_to(sim_ns + NS // 2), bool(peer.horizons))[1], 60.0)
        voice_pub.publish(Bool(data=True))
        peer.syllable(1, sim_ns - NS // 4, sim_ns)
        assert peer.spin_until(lambda: any(m.last_syllable_seq == 1 for _, m in peer.horizons), 5.0)
        advance_to(sim_ns + NS)
        assert not any(m.in_silence for _, m in peer.horizons if m.last_syllable_seq == 1)
        peer.horizons.clear()
        voice_pub.publish(Bool(data=False))
        assert peer.spin_until(lambda: any(m.in_silence for _, m in peer.horizons), 5.0)
        peer.horizons.clear()
        voice_pub.publish(Bool(data=True))
        assert peer.spin_until(lambda: any(not m.in_silence for _, m in peer.horizons), 5.0)
    finally:
        code, output = ros_test_utils.stop_node(node)
    assert code == 0 and "Traceback" not in output, output


def test_float_parameters_accept_integers(rclpy_context: Context,
                                          small_model: tuple[Path, RemappedGaussianHMM]) -> None:
    path, _ = small_model
    overrides = [Parameter("model_path", value=str(path)), Parameter("lateness_s", value=1),
                 Parameter("silence_floor", value=45)]
    node = GestureModelNode(context=rclpy_context, parameter_overrides=overrides)
    try:
        assert node.params["lateness_s"] == 1.0 and node.silence_floor == 45.0
    finally:
        node.destroy_node()


@pytest.mark.slow
def test_every_syllable_of_the_prosody_node_reaches_a_horizon(
    rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM], speech_dir: Path, repo_root: Path
) -> None:
    """The real producer: prosody_audio's node on a recorded sentence, in real time, default allowance."""
    path, _ = small_model
    model_node = start_node(f"model_path:={path}", "warn_interval_s:=0.0")
    peer = Peer(rclpy_context)
    syllables: list[SyllableProsody] = []
    peer.node.create_subscription(SyllableProsody, "syllables", syllables.append,
                                  QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    prosody = None
    try:
        # the model's horizons reach the peer before the speech starts (the prosody node only waits for the two
        # syllables subscribers): otherwise the horizons answering the first syllables can go out unmatched
        assert peer.spin_until(lambda: bool(peer.horizons), 30.0), "no horizon from the model node"
        prosody = ros_test_utils.start_node(
            "prosody_audio.prosody_node", f"file.path:={speech_dir / 'arctic_a0009.wav'}",
            "file.wait_for_subscribers:=2", "exit_when_done:=true",
            ros_args=["--params-file", str(repo_root / "config" / "prosody_audio.yaml")])
        assert peer.spin_until(lambda: prosody.poll() is not None, 60.0), "the prosody node did not finish"
        assert prosody.returncode == 0, prosody.communicate()[0]
        # the horizon answering the last syllable (a starved model node answers late)
        peer.spin_until(lambda: bool(syllables) and any(m.last_syllable_seq == syllables[-1].seq
                                                        for _, m in peer.horizons), 10.0)
        peer.spin_for(0.5)
        assert len(syllables) >= 5
        seen = {m.last_syllable_seq for _, m in peer.horizons}
        assert {s.seq for s in syllables} <= seen
    finally:  # the model node is stopped whatever failed (an orphan would serve the next run's domain)
        _, output = ros_test_utils.stop_node(model_node)
        if prosody is not None and prosody.poll() is None:
            prosody.kill()
    assert "dropped (" not in output and " syllables received, 0 dropped" in output, output


def test_parameter_sets_are_checked_and_the_node_keeps_serving(
        rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM]) -> None:
    path, _ = small_model
    node = start_node(f"model_path:={path}", "horizon_steps:=6", "watchdog_timout_s:=1.0")
    peer = Peer(rclpy_context)
    try:
        assert peer.spin_until(lambda: bool(peer.horizons), 30.0), "no horizon from the node"
        ros_test_utils.check_parameter_sets(peer.executor, peer.node, "gesture_model", refused=[
            ("horizon_steps", 0, "out of range"),
            ("silence_timeout_s", "soon", "parameter 'silence_timeout_s': expected a number in [0.01, 60] s, got a "
                                          "string 'soon'"),
            ("inference_mode", "viterbi", "read-only"),
            ("watchdog_timout_s", 2.0, "watchdog_timout_s"),
        ], accepted=("horizon_steps", 4))
        peer.horizons.clear()
        assert peer.spin_until(lambda: len(peer.horizons) >= 2, 10.0), "no horizon after the sets"
        assert all(len(m.mean) == 4 for _, m in peer.horizons)  # the new horizon length took effect
    finally:
        code, output = ros_test_utils.stop_node(node)
    assert code == 0, output
    assert "unknown parameter 'watchdog_timout_s'" in output and "Traceback" not in output
    assert "Failed to publish log message" not in output  # the summary after Ctrl-C is not logged to /rosout



@pytest.mark.parametrize("online_output", ["state_mean", "posterior_mean"])
def test_horizons_are_read_as_the_model_file_says(rclpy_context: Context, small_model: tuple[Path, RemappedGaussianHMM],
                                                  tmp_path: Path, online_output: str) -> None:
    """gesture-train records how its model's online predictions were validated (settings.online_output);
    the node reads horizons the same way."""
    _, model = small_model
    path = save_model(model, tmp_path / "model.npz",
                      settings={"steps_per_second": 3.0, "prosody_features": "raw", "silence_floor": FLOOR_DB,
                                "reading": "printed", "online_output": online_output})
    node = GestureModelNode(context=rclpy_context, parameter_overrides=[Parameter("model_path", value=str(path))])
    try:
        assert node.session.start(5 * NS).output == online_output
    finally:
        node.destroy_node()


def test_an_unknown_online_output_in_the_model_file_is_named(rclpy_context: Context,
                                                             small_model: tuple[Path, RemappedGaussianHMM],
                                                             tmp_path: Path) -> None:
    _, model = small_model
    path = save_model(model, tmp_path / "model.npz",
                      settings={"steps_per_second": 3.0, "prosody_features": "raw", "silence_floor": FLOOR_DB,
                                "online_output": "median"})
    with pytest.raises(ModelFileError, match=r"settings\.online_output is 'median'"):
        GestureModelNode(context=rclpy_context, parameter_overrides=[Parameter("model_path", value=str(path))])
