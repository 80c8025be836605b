"""ROS 2 node ``prosody_audio``: hears a file, a microphone or an audio topic and publishes one
``gesture_interfaces/SyllableProsody`` per syllable (Levine 2009, sections 4.1-4.2), as soon as the
progressive segmentation has decided it.

The analysis is :class:`prosody_audio.prosody_pipeline.ProsodyPipeline`; the sources feed it through
``file_playback``, ``audio_sources.MicrophoneSource`` and ``topic_input`` (which say how audio time maps
to ROS time, so ``use_sim_time`` works); this class wires parameters, timers, topics and a service to
them. Parameters: ``config/prosody_audio.yaml``.

Topics (``topic_style: plain`` names are relative and remappable; ``ros4hri`` uses
``/humans/voices/<voice_id>/<name>``): out ``syllables`` (SyllableProsody, reliable depth 100); with
``publish_frames`` ``pitch`` (Hz, NaN unvoiced) and ``intensity`` (dB), std_msgs/Float32 per 10 ms frame;
``voice_activity`` (ros4hri ``is_speaking``, std_msgs/Bool on every change, reliable + transient local);
``emphasis`` (ros4hri ``emphasis``, std_msgs/Header, ``stamp`` = the frame's ROS time) at each onset of a loud
syllable, seen on the intensity frames before the syllable ends (:mod:`prosody_audio.emphasis`);
in ``audio`` (``topic.audio_topic``: AudioStamped, or AudioDataStamped with AudioInfo on
``topic.audio_info_topic``). Service ``~/reset_speaker`` (std_srvs/Trigger) restarts the speaker
normalisation's calibration. Bad audio messages are dropped with one throttled warning line each.
"""

from __future__ import annotations

import sys
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool, Float32, Header
from std_srvs.srv import Trigger

from gesture_interfaces.msg import AudioDataStamped, AudioInfo, AudioStamped, SyllableProsody
from gesture_ros.main import run_node
from gesture_ros.parameters import ParameterError, ParameterNode
from prosody_audio.audio_io import AudioFile, AudioFormatError
from prosody_audio.audio_sources import FileSource, MicrophoneError, MicrophoneSource
from prosody_audio.file_playback import FilePlayback
from prosody_audio.node_parameters import PARAMETERS, name_prosody_parameter, prosody_config
from prosody_audio.prosody_pipeline import PipelineOutput, ProsodyPipeline
from prosody_audio.ros_conversions import ns_to_time, syllable_message, time_to_ns
from prosody_audio.topic_input import TopicAudioInput


class ProsodyNode(ParameterNode):
    """Audio in (file | mic | topic), syllable prosody out. See the module docstring."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("prosody_audio", PARAMETERS, **node_kwargs)
        self.done = False  # the file has been read to its end and flushed
        self.pipeline: ProsodyPipeline | None = None
        self._dropped_messages = 0
        self._voice_active_published: bool | None = None

        self._make_publishers()
        self.create_service(Trigger, "~/reset_speaker", self._on_reset_speaker)

        {"file": self._start_file, "mic": self._start_microphone, "topic": self._start_topic}[self.params["source"]]()

    prosody_config = staticmethod(prosody_config)

    # ----- outputs ------------------------------------------------------------------------------
    def _topic(self, plain_param: str, ros4hri_name: str) -> str:
        if self.params["topic_style"] == "ros4hri":
            return f"/humans/voices/{self.params['voice_id']}/{ros4hri_name}"
        return str(self.params[plain_param])

    def _make_publishers(self) -> None:
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        syllables_topic = self._topic("syllables_topic", "syllables")
        self.syllable_pub = self.create_publisher(SyllableProsody, syllables_topic, reliable)
        self.pitch_pub = self.intensity_pub = self.voice_pub = self.emphasis_pub = None
        if self.params["publish_emphasis"]:
            self.emphasis_pub = self.create_publisher(Header, self._topic("emphasis_topic", "emphasis"), reliable)
        if self.params["publish_frames"]:
            self.pitch_pub = self.create_publisher(Float32, self._topic("pitch_topic", "pitch"), reliable)
            self.intensity_pub = self.create_publisher(Float32, self._topic("intensity_topic", "intensity"), reliable)
        if self.params["publish_voice_activity"]:
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.voice_pub = self.create_publisher(Bool, self._topic("voice_activity_topic", "is_speaking"), latched)

    def _publish(self, output: PipelineOutput) -> None:
        frame_id = self.params["voice_id"]
        for stamped in output.syllables:
            self.syllable_pub.publish(syllable_message(stamped, frame_id))
        if self.pitch_pub is not None and self.intensity_pub is not None:
            for f0_hz, intensity_db in zip(output.frames.f0_hz, output.frames.intensity_db, strict=True):
                self.pitch_pub.publish(Float32(data=float(f0_hz)))
                self.intensity_pub.publish(Float32(data=float(intensity_db)))
        if self.emphasis_pub is not None:
            for onset_ns in output.emphasis_onsets:
                self.emphasis_pub.publish(Header(stamp=ns_to_time(onset_ns), frame_id=frame_id))
        if self.voice_pub is not None:
            for _, active in output.voice_activity:
                if active != self._voice_active_published:
                    self.voice_pub.publish(Bool(data=active))
                    self._voice_active_published = active

    def _new_pipeline(self, sample_rate: int) -> ProsodyPipeline:
        return ProsodyPipeline(sample_rate, self.prosody_config(self.params),
                               calibration_syllables=self.params["calibration_syllables"],
                               vad_hangover_s=self.params["vad_hangover_s"])

    def _on_reset_speaker(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.pipeline is None:
            response.success, response.message = False, "no audio yet: nothing to reset"
            return response
        self.pipeline.reset_speaker()
        response.success = True
        response.message = (f"speaker statistics cleared; recalibrating over {self.params['calibration_syllables']}"
                            " syllables")
        self.get_logger().info(response.message)
        return response

    # ----- file source --------------------------------------------------------------------------
    def _start_file(self) -> None:
        # decoded a block at a time while it plays: memory stays bounded for files of any length
        audio = AudioFile(self.params["file.path"])  # AudioFormatError -> main() exits non-zero
        self._audio_file = audio
        for problem in audio.quality.problems():
            self.get_logger().warning(f"{self.params['file.path']}: {problem}")
        self.get_logger().info(f"file {self.params['file.path']}: {audio.duration_s:.2f} s at {audio.sample_rate} Hz, "
                               f"{audio.source_channels} channel(s) {audio.subtype}; "
                               f"{'real time' if self.params['file.realtime'] else 'as fast as possible'}"
                               f"{', looping' if self.params['file.loop'] else ''}")
        self.playback = FilePlayback(
            FileSource(audio, audio.sample_rate, self.params["file.chunk_ms"] * 1e-3, self.params["file.loop"]),
            self.params["file.realtime"], self.params["file.start_delay_s"], self.params["file.wait_for_subscribers"])
        try:
            self.pipeline = self._new_pipeline(audio.sample_rate)
        except ValueError as error:  # e.g. pitch_ceiling_hz too high for an 8 kHz file
            raise ParameterError(f"{self.params['file.path']}: {name_prosody_parameter(str(error))}") from error
        period_s = self.params["file.chunk_ms"] * 1e-3 if self.params["file.realtime"] else 0.001
        self._file_timer = self.create_timer(period_s, self._on_file_timer)

    def _on_file_timer(self) -> None:
        assert self.pipeline is not None
        now_ns = self.get_clock().now().nanoseconds
        if self.playback.start(now_ns, self.syllable_pub.get_subscription_count()):
            self.pipeline.timeline.add_anchor(0.0, now_ns)  # audio t=0 <-> node clock now
        if self.playback.origin_ns is None:
            return
        for chunk in self.playback.due(now_ns):
            self._publish(self.pipeline.push(chunk.samples))
        if self.playback.exhausted:
            self._publish(self.pipeline.finish())
            if self.voice_pub is not None and self._voice_active_published:
                self.voice_pub.publish(Bool(data=False))  # no more voice after the end of the file
                self._voice_active_published = False
            self._file_timer.cancel()
            self._audio_file.close()
            self.done = True
            self.get_logger().info(f"end of file: {self.pipeline.next_seq} syllables published"
                                   + ("; exiting" if self.params["exit_when_done"] else "; idle"))

    # ----- microphone source --------------------------------------------------------------------
    def _start_microphone(self) -> None:
        device_param = self.params["mic.device"].strip()
        # MicrophoneError -> main() exits non-zero
        self.microphone = MicrophoneSource(device=device_param or None, sample_rate=self.params["mic.sample_rate"],
                                           block_ms=self.params["mic.block_ms"], channels=self.params["mic.channels"])
        self.microphone.start()
        self.pipeline = self._new_pipeline(self.params["mic.sample_rate"])
        self._mic_timer = self.create_timer(self.params["mic.block_ms"] * 1e-3, self._on_mic_timer)
        self.get_logger().info(f"microphone {device_param or 'default'} at {self.params['mic.sample_rate']} Hz started")

    def _on_mic_timer(self) -> None:
        assert self.pipeline is not None
        chunks = self.microphone.read()
        if not chunks:
            return
        if len(self.pipeline.timeline) == 0:
            # The last sample read was captured about now: audio t=0 is now minus what was read.
            read_ns = round(sum(chunk.duration_s for chunk in chunks) * 1e9)
            self.pipeline.timeline.add_anchor(0.0, self.get_clock().now().nanoseconds - read_ns)
        for chunk in chunks:
            self._publish(self.pipeline.push(chunk.samples))
        if report := self.microphone.overrun_report():
            self.get_logger().warning(report)

    # ----- topic source -------------------------------------------------------------------------
    def _start_topic(self) -> None:
        self.topic_input = TopicAudioInput(lambda rate: self.prosody_config(self.params).check_sample_rate(rate),
                                           self._new_pipeline)
        self._audio_info: AudioInfo | None = None
        # best_effort also matches reliable publishers; reliable does not match best-effort (sensor-data) ones
        reliability = (
            ReliabilityPolicy.RELIABLE if self.params["topic.reliability"] == "reliable"
            else ReliabilityPolicy.BEST_EFFORT
        )
        qos = QoSProfile(depth=self.params["topic.depth"], reliability=reliability)
        topic = self.params["topic.audio_topic"]
        if self.params["topic.audio_msg_type"] == "AudioStamped":
            self.create_subscription(AudioStamped, topic, self._on_audio_stamped, qos)
        else:
            self.create_subscription(AudioDataStamped, topic, self._on_audio_data_stamped, qos)
            self.create_subscription(AudioInfo, self.params["topic.audio_info_topic"], self._on_audio_info, qos)
        self.get_logger().info(f"listening to {self.params['topic.audio_msg_type']} on '{topic}'")

    def _on_audio_info(self, info: AudioInfo) -> None:
        self._audio_info = info

    def _on_audio_stamped(self, message: AudioStamped) -> None:
        self._handle_audio(message.header.stamp, message.info, message.audio.data)

    def _on_audio_data_stamped(self, message: AudioDataStamped) -> None:
        if self._audio_info is None:
            self._drop(f"no AudioInfo received yet on '{self.params['topic.audio_info_topic']}'")
            return
        self._handle_audio(message.header.stamp, self._audio_info, message.audio.data)

    def _drop(self, reason: str) -> None:
        self._dropped_messages += 1
        self.get_logger().warning(f"dropped audio message ({self._dropped_messages} so far): {reason}",
                                  throttle_duration_sec=1.0)

    def _handle_audio(self, stamp: Any, info: AudioInfo, data: Any) -> None:
        result = self.topic_input.push(bytes(data), info.sample_format, int(info.channels), int(info.sample_rate),
                                       time_to_ns(stamp), info.coding_format, self.get_clock().now().nanoseconds)
        if result.dropped is not None:
            self._drop(name_prosody_parameter(result.dropped))
            return
        if result.nonfinite_samples:
            self.get_logger().warning(f"{result.nonfinite_samples} NaN/inf samples replaced by 0",
                                      throttle_duration_sec=1.0)
        if result.restarted_from_hz is not None:
            self.get_logger().warning(f"sample rate changed from {result.restarted_from_hz} to "
                                      f"{info.sample_rate} Hz: analysis restarted (the open syllable was flushed)")
        self.pipeline = self.topic_input.pipeline
        for output in result.outputs:
            self._publish(output)

    def wait_for_delivery(self, timeout_s: float = 2.0) -> None:
        """Give reliable subscribers time to acknowledge the last syllables before the process ends."""
        self.syllable_pub.wait_for_all_acked(Duration(seconds=timeout_s))


def _spin(node: ProsodyNode) -> None:
    while node.context.ok() and not (node.done and node.params["exit_when_done"]):
        rclpy.spin_once(node, timeout_sec=0.1)
    node.wait_for_delivery()


def _stop(node: ProsodyNode) -> None:
    if node.params.get("source") == "mic" and hasattr(node, "microphone"):
        node.microphone.stop()


def main(args: list[str] | None = None) -> int:
    return run_node(ProsodyNode, args, name="prosody_audio", description=__doc__ or "", parameters=PARAMETERS,
                    spin=_spin, exit_codes={AudioFormatError: 1, MicrophoneError: 1}, on_exit=_stop)


if __name__ == "__main__":
    sys.exit(main())
