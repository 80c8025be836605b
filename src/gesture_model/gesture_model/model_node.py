"""ROS 2 node ``gesture_model``: syllable prosody in, predicted motion-parameter horizons out (Levine 2009,
sections 5.5 and 7.1).

The work is done by :class:`gesture_model.online_synthesis.OnlineSynthesizer` (online grid + online
decoder + horizon); this class wires parameters, the subscription, the publisher and the step timer to it.
Parameters: ``config/gesture_model.yaml``.

Parameters: the table ``PARAMETERS`` (``gesture_model_node --help`` prints it); ``horizon_steps``,
``silence_timeout_s`` and ``warn_interval_s`` can be set while the node runs.

Topics (relative names, remapped by ``config/graph.yaml``):

- input ``syllables``: ``gesture_interfaces/SyllableProsody``, reliable, depth 100.
- input ``voice_activity``: ``std_msgs/Bool`` (the prosody node's, latched), when ``voice_activity`` is true:
  once heard, the silence begins when the voice stops and a horizon is published at each change.
- output ``horizon``: ``gesture_interfaces/MotionHorizon``, reliable, depth 10 — published once per grid
  step (a timer on the node clock, so ``use_sim_time`` works), after every accepted syllable, and once
  when ``silence_timeout_s`` has passed since the last one (the first horizon with ``in_silence``: the
  planner settles at once, not up to a grid step later).

Clock: syllable stamps and the node clock must be the same ROS time (the prosody node stamps with its own
node clock; run both with or both without ``use_sim_time``). The grid's epoch is the whole second of ROS
time at the first clock reading (under sim time: at the first /clock message).

Bad messages never stop the node: invalid, late and out-of-order syllables are dropped with a warning
naming the field and value, at most once per ``warn_interval_s`` per kind (with a count of the ones not
shown). Bad parameters or model files stop it at start with one error line (exit status 2 for a
parameter, 1 for the model file); a bad value set while it runs is refused with the reason.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from gesture_interfaces.msg import MotionHorizon, SyllableProsody
from gesture_model.default_model import DefaultModelMissing, default_model_path
from gesture_model.horizon_conversions import horizon_cdr, message_field, syllable_from_message
from gesture_model.inference import DEFAULT_ONLINE_OUTPUT, OUTPUTS
from gesture_model.model_io import ModelFileError, load_model, read_metadata
from gesture_model.models import LatentStateModel
from gesture_model.node_parameters import PARAMETERS
from gesture_model.online_grid import FEATURE_RANGES, Verdict
from gesture_model.online_synthesis import HorizonPrediction, OnlineSynthesizer
from gesture_model.synthesis_session import SessionSettings, SynthesisSession
from gesture_model.train_cli import PROSODY_FEATURES
from gesture_ros.main import run_node, say
from gesture_ros.parameters import ParameterError, ParameterNode
from gesture_ros.stamps import NS_PER_S
from gesture_ros.throttle import ThrottledWarnings


class GestureModelNode(ParameterNode):
    """Syllables in, MotionHorizon out. See the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("gesture_model", PARAMETERS, **kwargs)
        self.model_path = self._model_path()
        metadata = read_metadata(self.model_path)
        model = load_model(self.model_path)
        if not isinstance(model, LatentStateModel):
            raise ModelFileError(self.model_path, f"holds a {metadata.model_class}, which has no hidden states; "
                                 "the node's online inference (section 5.5) needs an HMM-family model")
        settings = metadata.settings
        self._check_steps_per_second(settings)
        self.prosody_features = self._prosody_features(settings)
        ranges = FEATURE_RANGES[self.prosody_features]
        floor = self.params["silence_floor"]
        if math.isnan(floor):
            if "silence_floor" not in settings:
                raise ParameterError(f"parameter 'silence_floor': the model file {self.model_path} records "
                                         f"no settings.silence_floor; set the parameter ({ranges.units[2]})")
            floor = float(settings["silence_floor"])
        elif not ranges.intensity[0] <= floor <= ranges.intensity[1]:
            raise ParameterError(f"parameter 'silence_floor': {floor!r} is outside {list(ranges.intensity)} "
                                     f"{ranges.units[2]}, the {self.prosody_features} intensity of this model")
        self.silence_floor = floor
        self.initial_f0_hz = float(model.input_mean_[0])
        self.model = model
        self.model_name = f"{self.model_path.stem}:{metadata.model_class}"
        # which section-3.3 reading the model predicts (train_cli stores it); the planner checks it
        self.parameter_reading = str(settings.get("reading", ""))
        # how horizons are read: what the model was validated with (gesture-train --online-output)
        self.online_output = str(settings.get("online_output", DEFAULT_ONLINE_OUTPUT))
        if self.online_output not in OUTPUTS:
            raise ModelFileError(self.model_path, f"settings.online_output is {self.online_output!r}; expected one of "
                                 f"{OUTPUTS}")
        self.session = self._session()
        self.synthesizer: OnlineSynthesizer | None = None
        self.epoch_ns: int | None = None
        self.horizons_published = 0
        self.syllables_received = 0
        self.voice_messages_received = 0
        self.syllables_dropped = 0  # invalid, late or out of order
        self.warnings = ThrottledWarnings(self.params["warn_interval_s"], self.get_logger().warning)

        self.horizon_pub = self.create_publisher(
            MotionHorizon, "horizon", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.create_subscription(SyllableProsody, "syllables", self._on_syllable,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        if self.params["voice_activity"]:
            self.create_subscription(Bool, "voice_activity", self._on_voice_activity, QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_timer(1.0 / self.params["steps_per_second"], self._on_tick)
        self._silence_timer: Any = None  # one-shot: publishes when the silence after a syllable begins
        self.get_logger().info(
            f"model {self.model_path} ({metadata.model_class}, {model.n_states} states, c_x={model.input_context}), "
            f"mode {self.params['inference_mode']}, horizon {self.params['horizon_steps']} steps at "
            f"{self.params['steps_per_second']:g}/s, {self.prosody_features} prosody, silence floor {floor:.2f}, "
            f"parameter reading {self.parameter_reading or 'not recorded'}")

    # ------------------------------------------------------------------------------------------ setup
    def on_parameters_set(self, changed: dict[str, Any]) -> None:
        self.warnings.interval_s = self.params["warn_interval_s"]
        if self.synthesizer is None:  # built at the first clock reading, from self.params
            self.session = self._session()
        else:
            self.synthesizer.horizon_steps = self.params["horizon_steps"]
            self.synthesizer.silence_timeout_s = self.params["silence_timeout_s"]

    def _model_path(self) -> Path:
        if self.params["model_path"]:
            return Path(self.params["model_path"]).expanduser()
        try:
            return default_model_path()
        except DefaultModelMissing as error:
            raise ModelFileError("(default model)", str(error)) from None

    def _check_steps_per_second(self, settings: dict[str, Any]) -> None:
        rate = self.params["steps_per_second"]
        trained = settings.get("steps_per_second")
        if trained is None:
            self.get_logger().warning(f"model file {self.model_path} does not record steps_per_second; "
                                      f"assuming it matches the parameter ({rate:g})")
        elif abs(float(trained) - rate) > 1e-9:
            raise ParameterError(f"parameter 'steps_per_second': {rate:g} differs from the {float(trained):g} "
                                     f"steps per second the model {self.model_path} was trained on")

    def _prosody_features(self, settings: dict[str, Any]) -> str:
        """Which SyllableProsody fields the model was trained on: "raw" or "speaker_normalized"."""
        features = settings.get("prosody_features")
        if features is None:
            features = "raw"  # files written before the corpus had normalised features: raw x
            self.get_logger().warning(f"model file {self.model_path} does not record prosody_features; "
                                      "assuming raw (Hz, Hz/s, dB)")
        if features not in PROSODY_FEATURES:
            raise ModelFileError(self.model_path, f"settings.prosody_features is {features!r}; this node feeds "
                                 f"one of {PROSODY_FEATURES} (see gesture_model.online_grid)")
        return str(features)

    def _session(self) -> SynthesisSession:
        """The synthesis on ROS time; its grid starts at the first clock reading (SynthesisSession.start)."""
        p = self.params
        return SynthesisSession(self.model, SessionSettings(
            self.silence_floor, self.initial_f0_hz, self.prosody_features, p["steps_per_second"], p["lateness_s"],
            p["inference_mode"], p["horizon_steps"], p["silence_timeout_s"], self.online_output))

    # ------------------------------------------------------------------------------------------ callbacks
    def _now(self) -> int | None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns <= 0:
            return None  # sim time before the first /clock message
        if self.synthesizer is None:
            self.synthesizer = self.session.start(now_ns)
            self.epoch_ns = self.session.epoch_ns
        return now_ns

    def _on_tick(self) -> None:
        now_ns = self._now()
        if now_ns is None:
            return
        prediction, restarted = self.session.tick(now_ns)
        if restarted:
            self.get_logger().info("clock jumped: online state restarted at the current step")
        self._publish(prediction, now_ns)

    def _on_syllable(self, message: SyllableProsody) -> None:
        self.syllables_received += 1
        now_ns = self._now()
        if now_ns is None:
            self._warn("no_clock", f"syllable seq {message.seq} dropped: the node clock has not started")
            return
        verdict, prediction = self.session.add_syllable(
            lambda epoch_ns: syllable_from_message(message, epoch_ns, self.prosody_features), now_ns)
        if prediction is None:
            self.syllables_dropped += 1
            self._warn(f"{verdict.status}:{verdict.field}", self._describe(message, verdict))
            return
        self._publish(prediction, now_ns)
        if self.params["silence_horizon"]:
            self._arm_silence_timer(self.session.seconds_until_silence(now_ns))

    def _on_voice_activity(self, message: Bool) -> None:
        self.voice_messages_received += 1
        now_ns = self._now()
        if now_ns is None:
            return
        prediction = self.session.voice_activity(bool(message.data), now_ns)
        if prediction is not None:
            self._publish(prediction, now_ns)
        if self.params["silence_horizon"]:
            self._arm_silence_timer(self.session.seconds_until_silence(now_ns))

    def _arm_silence_timer(self, delay_s: float) -> None:
        """Publish once ``delay_s`` from now (just after the silence begins), replacing an earlier one-shot."""
        if self._silence_timer is not None:
            self.destroy_timer(self._silence_timer)
        self._silence_timer = self.create_timer(max(delay_s, 0.0) + 1e-3, self._on_silence)

    def _on_silence(self) -> None:
        if self._silence_timer is not None:
            self.destroy_timer(self._silence_timer)
            self._silence_timer = None
        self._on_tick()

    # ------------------------------------------------------------------------------------------ helpers
    def _publish(self, prediction: HorizonPrediction, now_ns: int) -> None:
        assert self.epoch_ns is not None
        # as CDR bytes: no message object per step (two sequences of MotionParameters)
        self.horizon_pub.publish(horizon_cdr(prediction, self.epoch_ns, now_ns, self.model_name,
                                             self.params["inference_mode"], self.parameter_reading))
        self.horizons_published += 1

    def _describe(self, message: SyllableProsody, verdict: Verdict) -> str:
        """The warning for a dropped syllable, naming the message field it came from."""
        detail = verdict.message
        field = message_field(verdict.field, self.prosody_features)
        if field != verdict.field and detail.startswith(f"{verdict.field}="):
            detail = field + detail[len(verdict.field):]
        text = f"syllable seq {message.seq} dropped ({verdict.status}): {detail}"
        if verdict.field in ("start_s", "end_s"):
            text += f" [times in s since ROS time {(self.epoch_ns or 0) / NS_PER_S:.0f} s]"
        return text

    def summary(self) -> str:
        return (f"{self.horizons_published} horizons published; {self.syllables_received} syllables received, "
                f"{self.syllables_dropped} dropped")

    def _warn(self, key: str, text: str) -> None:
        self.warnings.warn(key, text)


def main(args: list[str] | None = None) -> int:
    return run_node(GestureModelNode, args, name="gesture_model", description=__doc__ or "", parameters=PARAMETERS,
                    exit_codes={ModelFileError: 1}, on_exit=lambda node: say(node, node.summary()))


if __name__ == "__main__":
    sys.exit(main())
