"""The one-command demo: speech in, a gesturing character out (run it through ``bash scripts/demo.sh``).

    bash scripts/demo.sh [--wav FILE | --mic | --bag BAG] [-o output/demo]

Runs the ``demo`` graph of config/graph.yaml (prosody_audio -> gesture_model -> motion_planner -> simulator,
plus bag_recorder) in real time on

- the project's own utterance (default; ``gesture_bringup.make_utterance``, espeak-ng, cached in .cache/demo/),
- ``--wav FILE``: any recording (mono-mixed, 1.5 s of silence appended so the last gesture is seen),
- ``--mic``: the default microphone, live, printing syllable-end -> horizon latency as it goes (Ctrl-C or
  ``--seconds`` to stop),
- ``--bag BAG``: a recorded run's /speech/syllables replayed by ``bag_player`` at their recorded timing
  (``replay`` graph), moved to the present (see :func:`restamped_syllables` and docs/demo.md); when BAG is a
  demo's ``bag/``, that demo's ``speech.wav`` goes on the new video too,

and writes to the output folder: ``demo.mp4`` (the character, with the speech on its audio track),
``bag/`` (rosbag2 MCAP of every pipeline topic), ``plot.png`` (prosody, predicted parameters and executed
joint speed on one time axis, read from the bag), ``summary.json`` and ``nodes.log``.

Real time, not sim time: the file source is paced by the wall clock like a microphone and every node runs
on the system clock. The live simulator does not render (OpenGL on a loaded 2-core machine made it fall
seconds behind real time); the video is rendered after the run from the recorded /joint_states (the
executed motion, interpolated at each frame's ROS time), and the speech is placed on the same ROS time
axis: the audio's origin is recovered from the syllable stamps against the prosody analysis replayed
offline on the same file (:func:`run_analysis.audio_origin_ns`, exact to the nanosecond because the node
maps audio time to ROS time through a single anchor). Video and sound cannot drift apart, whatever the load.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from gesture_bringup import run_analysis
from gesture_bringup.graph_spec import GraphSpecError, load_graph, share_dir
from gesture_bringup.run_graph import GraphRun, GraphRunError

#: the checkout (scripts/env.sh sets GESTURE_ROOT; scripts/demo.sh runs from it): .cache/ and output/ are its own
WORKSPACE = Path(os.environ.get("GESTURE_ROOT") or Path.cwd())
CACHE = WORKSPACE / ".cache" / "demo"
TAIL_S = 1.5
# --bag: the replayed syllables are stamped to start this long after the player is launched; a player that
# is not ready by then (a busy machine) is started again with the next margin on a bag stamped anew
REPLAY_START_MARGINS_S = (6.0, 15.0, 40.0)
# the video starts this long before the speech
VIDEO_LEAD_S = 0.5
_SHOWN = ("WARN", "ERROR", "Traceback", "Error", "end of file", "closed,", "wrote ", "replay done", "library:",
          "model /", "recording to", "microphone")


class DemoError(RuntimeError):
    """The demo cannot run or finish; the message says what to do."""


class ReplayStartMissed(DemoError):
    """The bag player was not ready to resume at the time its replayed syllables were stamped to start."""


# ----- inputs -----------------------------------------------------------------------------------------


def default_utterance(phrases: int) -> Path:
    """The project's utterance (espeak-ng, deterministic), made once and cached."""
    path = CACHE / f"utterance_{phrases}phrases.wav"
    if not path.is_file():
        import soundfile as sf

        from gesture_bringup.make_utterance import make_utterance

        samples, rate = make_utterance(phrases, tail_s=TAIL_S)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.wav")
        sf.write(tmp, samples, rate, subtype="PCM_16")
        tmp.replace(path)
    return path


def prepare_wav(source: Path, output: Path) -> float:
    """A mono 16-bit copy of ``source`` with TAIL_S of silence appended; returns its duration (s)."""
    import soundfile as sf

    try:
        samples, rate = sf.read(source, dtype="float64", always_2d=True)
    except (OSError, RuntimeError, sf.LibsndfileError) as error:
        raise DemoError(f"--wav {source}: cannot read it as audio ({error})") from error
    if samples.size == 0:
        raise DemoError(f"--wav {source}: the file holds no samples")
    mono = samples.mean(axis=1)
    mono = np.concatenate([mono, np.zeros(round(TAIL_S * rate))])
    output.parent.mkdir(parents=True, exist_ok=True)
    sf.write(output, np.clip(mono, -1.0, 1.0), rate, subtype="PCM_16")
    return mono.size / rate


def check_microphone() -> str:
    """The prosody node's microphone (its parameter file's ``mic`` settings) exists and can capture; what it is.

    Checked before the graph starts, so a missing device is the one error, not one among the nodes'.
    """
    import yaml

    from prosody_audio.audio_sources import MicrophoneError, MicrophoneSource

    params_file = load_graph().nodes["prosody_audio"].params_file
    mic = (yaml.safe_load(params_file.read_text())["prosody_audio"]["ros__parameters"].get("mic") or {})
    try:
        source = MicrophoneSource(mic.get("device") or None, int(mic.get("sample_rate", 16000)),
                                  float(mic.get("block_ms", 10.0)), int(mic.get("channels", 1)))
        source.check()
    except MicrophoneError as error:
        raise DemoError(f"--mic: {error} (microphone settings: {params_file}, mic.*)") from error
    return "default input" if source.device is None else f"input device {source.device}"


def ensure_assets() -> Path:
    """The default model and motion library exist (built and cached under .cache/ when missing)."""
    from gesture_model.default_model import build_default_model, find_default_model

    model = find_default_model()
    if model is None:
        print("[demo] building the default model (synthetic corpus + remapped HMM, about a minute) ...",
              flush=True)
        model = build_default_model()
    from motion_planner.default_library import default_library_path, load_default_library

    if not default_library_path().is_file():
        print("[demo] building the default motion library (the character's gesture vocabulary) ...", flush=True)
        load_default_library()
    return model


# ----- the graph's output -----------------------------------------------------------------------------


def log_sink(log: TextIO, console: bool = True) -> Any:
    """Every node line to the log file; warnings, errors and progress lines to the console too."""

    def sink(name: str, line: str) -> None:
        log.write(f"[{name}] {line}\n")
        log.flush()
        if console:
            _console_filter(name, line)

    return sink


def _console_filter(name: str, line: str) -> None:
    if any(key in line for key in _SHOWN):
        print(f"[{name}] {line[:300]}", flush=True)


# ----- live latency (microphone mode) -----------------------------------------------------------------


def start_latency_monitor() -> tuple[Any, Any, threading.Thread]:
    """An rclpy node printing, per syllable, the time from its end to the first horizon that includes it."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from gesture_interfaces.msg import MotionHorizon, SyllableProsody

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("demo_latency_monitor", context=context)
    ends: dict[int, int] = {}
    reported = {"seq": -1}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

    def on_syllable(message: SyllableProsody) -> None:
        ends[int(message.seq)] = message.end.sec * 1_000_000_000 + message.end.nanosec

    def on_horizon(message: MotionHorizon) -> None:
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        for seq in range(reported["seq"] + 1, int(message.last_syllable_seq) + 1):
            if seq in ends:
                print(f"[latency] syllable {seq}: end -> horizon {(stamp - ends.pop(seq)) / 1e6:6.1f} ms", flush=True)
        reported["seq"] = max(reported["seq"], int(message.last_syllable_seq))

    node.create_subscription(SyllableProsody, "/speech/syllables", on_syllable, qos)
    node.create_subscription(MotionHorizon, "/gesture/horizon", on_horizon, qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin() -> None:
        try:
            while context.ok():
                executor.spin_once(timeout_sec=0.1)
        except Exception:  # the context shut down under us at exit
            pass

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    return context, executor, thread


def stop_latency_monitor(monitor: tuple[Any, Any, threading.Thread]) -> None:
    context, executor, thread = monitor
    context.try_shutdown()
    thread.join(timeout=2.0)
    executor.shutdown(timeout_sec=1.0)


# ----- bag replay -------------------------------------------------------------------------------------


def restamped_syllables(source: Path, output: Path, first_at_ns: int) -> int:
    """Copy ``source``'s /speech/syllables to a new bag, every time shifted so the first arrives at ``first_at_ns``.

    The shift applies to the bag's receive times and to the stamps inside the messages (header, start, end,
    peak), so a replay at recorded timing on the wall clock is the original run moved to the present.
    Returns the shift (ns). BagError if the bag cannot be read or has no syllables.
    """
    import dataclasses

    from gesture_bag.bag_io import BagError, BagReader, BagWriter, MessageTypes

    types = MessageTypes()
    with BagReader(source) as reader:
        info = reader.topics.get(run_analysis.SYLLABLES_TOPIC)
        if info is None or info.message_count == 0:
            raise BagError(f"bag {source}: no {run_analysis.SYLLABLES_TOPIC} messages to replay "
                           f"(it has {sorted(reader.topics)})")
        messages = list(reader.messages([run_analysis.SYLLABLES_TOPIC]))
    shift = first_at_ns - min(m.timestamp_ns for m in messages)
    time_type = types.typestore.types["builtin_interfaces/msg/Time"]

    def moved(stamp: Any) -> Any:
        total = stamp.sec * 1_000_000_000 + stamp.nanosec + shift
        return time_type(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)

    with BagWriter(output, "mcap", overwrite=True, types=types) as writer:
        writer.add_topic(run_analysis.SYLLABLES_TOPIC, info.msgtype, info.offered_qos_profiles)
        for message in messages:
            decoded: Any = types.typestore.deserialize_cdr(message.data, info.msgtype)  # a generated dataclass
            decoded = dataclasses.replace(
                decoded, header=dataclasses.replace(decoded.header, stamp=moved(decoded.header.stamp)),
                start=moved(decoded.start), end=moved(decoded.end), peak=moved(decoded.peak))
            writer.write(run_analysis.SYLLABLES_TOPIC, message.timestamp_ns + shift,
                         bytes(types.typestore.serialize_cdr(decoded, info.msgtype)))
    return shift


def resume_player_at(wall_ns: int, timeout_s: float = 20.0) -> None:
    """Call the bag player's ~/resume (std_srvs/Trigger) when the system clock reaches ``wall_ns``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("demo_replay_starter", context=context)
        client: Any = node.create_client(Trigger, "/bag_player/resume")
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise DemoError(f"the bag player's /bag_player/resume service did not appear within {timeout_s:.0f} s")
        wait_s = (wall_ns - time.time_ns()) / 1e9
        if wait_s < 0:
            raise ReplayStartMissed(f"the bag player was ready {-wait_s:.1f} s after the replay's stamped start")
        time.sleep(wait_s)
        future = client.call_async(Trigger.Request())
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=5.0)
        result = future.result() if future.done() else None
        if result is None or not result.success:
            raise DemoError("the bag player did not resume")
    finally:
        context.try_shutdown()


def start_replay(graph_run: GraphRun, bag: Path, replay_input: Path) -> None:
    """Start the ``replay`` graph's bag player on ``bag``'s syllables moved to the present and resume it when
    the first is due; a player not ready in time is stopped and started again with a longer margin."""
    for margin_s in REPLAY_START_MARGINS_S:
        play_at = time.time_ns() + round(margin_s * 1e9)
        try:
            restamped_syllables(bag, replay_input, play_at)
        except Exception as error:  # BagError, or a bag whose syllables do not decode
            raise DemoError(f"--bag {bag}: {error}") from error
        graph_run.start(["bag_player"])
        # the recorder finds the player's topic by polling the graph: wait for it up to the start
        if "bag_recorder" in graph_run.argv:
            try:
                graph_run.wait_subscribed({"bag_recorder": [run_analysis.SYLLABLES_TOPIC]},
                                          max(0.1, (play_at - time.time_ns()) / 1e9 - 0.5))
            except GraphRunError:
                if graph_run.failed():
                    raise
                print("[demo] warning: the recorder has not subscribed to the syllables yet; the bag may "
                      "miss the first ones", flush=True)
        try:
            resume_player_at(play_at)
            return
        except ReplayStartMissed as missed:
            print(f"[demo] {missed} (start margin {margin_s:g} s): starting it again", flush=True)
            graph_run.stop_node("bag_player")
    raise DemoError(f"the bag player was not ready within {REPLAY_START_MARGINS_S[-1]:g} s of its start; "
                    "is the machine overloaded?")


# ----- after the run ----------------------------------------------------------------------------------


def offline_syllable_starts(wav: Path) -> tuple[np.ndarray, np.ndarray]:
    """The prosody node's analysis replayed on the file in its chunks: (seq, start in audio seconds)."""
    import yaml

    from prosody_audio.audio_io import read_audio
    from prosody_audio.audio_sources import FileSource
    from prosody_audio.config import ProsodyConfig
    from prosody_audio.prosody_pipeline import DEFAULT_VAD_HANGOVER_S, ProsodyPipeline

    params_file = load_graph().nodes["prosody_audio"].params_file
    params = yaml.safe_load(params_file.read_text())["prosody_audio"]["ros__parameters"]
    known = set(ProsodyConfig.__dataclass_fields__)
    config = ProsodyConfig(**{k: v for k, v in (params.get("prosody") or {}).items() if k in known})
    loaded = read_audio(wav)
    pipeline = ProsodyPipeline(loaded.sample_rate, config,
                               calibration_syllables=int(params.get("calibration_syllables", 20)),
                               vad_hangover_s=float(params.get("vad_hangover_s", DEFAULT_VAD_HANGOVER_S)))
    pipeline.timeline.add_anchor(0.0, 0)
    chunk_ms = float((params.get("file") or {}).get("chunk_ms", 10.0))
    source = FileSource(loaded.samples, loaded.sample_rate, chunk_ms * 1e-3, False)
    seqs: list[int] = []
    starts: list[float] = []
    while (chunk := source.next_chunk()) is not None:
        for s in pipeline.push(chunk.samples).syllables:
            seqs.append(s.seq)
            starts.append(s.syllable.start_s)
    for s in pipeline.finish().syllables:
        seqs.append(s.seq)
        starts.append(s.syllable.start_s)
    return np.array(seqs, dtype=np.int64), np.array(starts, dtype=float)


def write_aligned_audio(speech: Path, lead_s: float, duration_s: float, output: Path) -> Path:
    """``speech`` starting ``lead_s`` into a track of exactly ``duration_s`` (silence around it), 16-bit WAV."""
    import soundfile as sf

    samples, rate = sf.read(speech, dtype="float64", always_2d=True)
    mono = samples.mean(axis=1)
    track = np.zeros(max(1, round(duration_s * rate)))
    first = round(lead_s * rate)
    src_from = max(0, -first)
    dst_from = max(0, first)
    n = max(0, min(mono.size - src_from, track.size - dst_from))
    track[dst_from:dst_from + n] = mono[src_from:src_from + n]
    sf.write(output, track, rate, subtype="PCM_16")
    return output


def render_video(run: run_analysis.RunData, output: Path, start_ns: int, end_ns: int, fps: float, width: int,
                 height: int, audio: Path | None) -> int:
    """Render the executed motion (recorded /joint_states, interpolated at each frame's ROS time) to an MP4.

    Frame k shows the simulated character at ROS time ``start_ns + k / fps``; rendering after the run keeps
    the live simulator free of OpenGL work (it must keep real time) and puts video and speech on one clock.
    """
    from gesture_sim.renderer import Renderer, VideoWriter
    from gesture_sim.simulation import Simulation

    js = run.joint_states
    humanoid = Simulation().humanoid
    missing = [n for n in humanoid.joint_names if n not in js.names]
    if js.stamp_ns.size < 2 or missing:
        raise DemoError(f"cannot render {output}: {js.stamp_ns.size} joint states recorded"
                        + (f", joints {missing} missing" if missing else ""))
    columns = [js.names.index(n) for n in humanoid.joint_names]
    order = np.argsort(js.stamp_ns, kind="stable")
    stamps = js.stamp_ns[order].astype(float)
    positions = js.positions[order][:, columns]
    frame_times = start_ns + np.arange(0, max(1, int((end_ns - start_ns) * fps / 1e9))) * (1e9 / fps)
    with Renderer(humanoid.model, width, height) as renderer, \
            VideoWriter(output, fps, width, height, audio_path=audio) as video:
        for t in frame_times:
            pose = np.array([np.interp(t, stamps, positions[:, j]) for j in range(len(columns))])
            humanoid.reset(pose)
            video.append(renderer.render(humanoid.data))
        return video.frames_written


def summarise(run: run_analysis.RunData, extra: dict[str, Any]) -> dict[str, Any]:
    latency = run_analysis.syllable_to_horizon_latency_s(run)
    js = run.joint_states
    behind = (js.receive_ns - js.stamp_ns) / 1e9 if js.stamp_ns.size else np.zeros(0)
    summary = {
        "message_counts": run.counts,
        "syllables": int(run.syllables.seq.size),
        "horizons": int(run.horizons.stamp_ns.size),
        "syllable_end_to_horizon_ms": {
            "n": int(latency.size),
            "p50": float(np.percentile(latency, 50) * 1e3) if latency.size else None,
            "p99": float(np.percentile(latency, 99) * 1e3) if latency.size else None,
        },
        "joint_states_receive_minus_stamp_ms_max": float(behind.max() * 1e3) if behind.size else None,
    }
    summary.update(extra)
    return summary


# ----- main -------------------------------------------------------------------------------------------


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="scripts/demo.sh", description=__doc__.split("\n")[0])
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--wav", type=Path, help="a recording (WAV/FLAC) instead of the project's utterance")
    source.add_argument("--mic", action="store_true", help="live from the default microphone (Ctrl-C stops)")
    source.add_argument("--bag", type=Path, help="replay a recorded run's /speech/syllables")
    parser.add_argument("-o", "--output", type=Path, default=WORKSPACE / "output" / "demo", help="output folder")
    parser.add_argument("--phrases", type=int, default=4, help="phrases of the project's utterance (1-4)")
    parser.add_argument("--seconds", type=float, default=0.0, help="--mic: stop after this long (0: Ctrl-C)")
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--fps", type=float, default=25.0)
    parser.add_argument("--model", type=Path, help="gesture model .npz (default: the default model)")
    parser.add_argument("--library", type=Path, help="motion library .npz (default: the default library; build one "
                        "from BVH files with python -m motion_planner.corpus_library)")
    parser.add_argument("--scale-matching", choices=("off", "quantile"), default="off",
                        help="quantile: map the model's horizons onto the library's parameter scale")
    parser.add_argument("--live-latency", action="store_true",
                        help="print syllable end -> horizon latency as it goes (always on with --mic)")
    return parser.parse_args(argv)


def run_demo(args: argparse.Namespace) -> dict[str, Any]:
    out: Path = args.output.resolve()
    if out.exists() and any(out.iterdir()):
        if not (out / "summary.json").is_file() and not (out / "nodes.log").is_file():
            raise DemoError(f"output folder {out} exists and is not a previous demo's output; choose another -o")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # one machine unless told otherwise
    started = time.monotonic()
    if args.mic:
        print(f"[demo] microphone: {check_microphone()}", flush=True)
    model = args.model.resolve() if args.model else ensure_assets()
    speech: Path | None = None
    if args.mic:
        graph, mode = "demo", "mic"
    elif args.bag:
        graph, mode = "replay", "bag"
    else:
        graph, mode = "demo", "file"
        speech = out / "speech.wav"
        if args.wav:
            prepare_wav(args.wav, speech)
        else:
            shutil.copyfile(default_utterance(args.phrases), speech)
    values = {
        "bag_output": str(out / "bag"),
        "model_path": str(model),
        "exit_when_done": "true",
        "horizon_scale_matching": args.scale_matching,
    }
    if args.library is not None:
        if not args.library.is_file():
            raise DemoError(f"--library {args.library}: no such file")
        values["library_path"] = str(args.library.resolve())
    extra: dict[str, list[str]] = {"simulator": ["-p", f"snapshot_dir:={out / 'snapshots'}"]}
    if mode == "file":
        assert speech is not None
        # the file starts once the model and the recorder listen
        listeners = 3 if args.live_latency else 2  # + the latency monitor
        values.update(audio_source="file", audio_file=str(speech), audio_wait_for_subscribers=str(listeners))
    elif mode == "mic":
        values.update(audio_source="mic")
    else:
        # the recorded syllables, moved to the present and replayed at their recorded timing on the wall clock
        # (see docs/demo.md: the real-time simulator cannot follow a bag's /clock)
        replay_input = out / "replay_input"
        # the demo starts the replay itself (paused player, resumed at the instant the syllables were moved
        # to), after the recorder subscribed to them: the player must not wait on its own as well
        values.update(bag=str(replay_input), replay_wait_for_subscribers="0")
        extra["bag_player"] = ["-p", "start_paused:=true", "-p", "start_delay_s:=0.0"]
        if (args.bag.parent / "speech.wav").is_file():  # a demo's output folder: its speech goes on the video
            speech = out / "speech.wav"
            shutil.copyfile(args.bag.parent / "speech.wav", speech)
    log_path = out / "nodes.log"
    with log_path.open("w") as log:
        try:
            graph_run = GraphRun(load_graph(), graph, values, log_sink(log), extra, cwd=WORKSPACE)
        except GraphSpecError as error:
            raise DemoError(str(error)) from error
        first = "prosody_audio" if mode != "bag" else "bag_player"
        print(f"[demo] {mode} mode, graph '{graph}': {', '.join(graph_run.argv)}; logs in {log_path}", flush=True)
        monitor = None
        interrupted = False
        reason = ""
        try:
            graph_run.start(n for n in graph_run.argv if n != first)
            # ready: model, planner and simulator subscribed to their inputs, and the recorder to what they
            # publish (their first messages come before the speech, and a late subscription would miss them)
            graph_run.wait_subscribed()
            if mode == "mic" or args.live_latency:
                monitor = start_latency_monitor()
            if mode == "bag":
                start_replay(graph_run, args.bag, out / "replay_input")
            else:
                graph_run.start([first])
            if mode == "mic":
                print("[demo] listening: speak now (Ctrl-C to stop)", flush=True)
            deadline = time.monotonic() + args.seconds if args.seconds > 0 else None
            reason = graph_run.wait_for_end(deadline=deadline)
        except KeyboardInterrupt:
            interrupted = True
            print("\n[demo] stopping", flush=True)
        except GraphRunError as error:
            reason = str(error)
        finally:
            codes = graph_run.stop()
            if monitor is not None:
                stop_latency_monitor(monitor)
    failed = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if failed and not interrupted:
        raise DemoError(f"{reason or 'nodes failed'} (exit codes {failed}); see {log_path}")
    if not interrupted and reason != "time is up" and not reason.endswith("finished"):
        raise DemoError(f"{reason}; see {log_path}")
    print(f"[demo] graph stopped after {time.monotonic() - started:.1f} s; writing outputs", flush=True)

    run = run_analysis.load_run(out / "bag")
    extra_summary: dict[str, Any] = {"mode": mode, "model": str(model), "bag": str(out / "bag")}
    audio_origin = None
    video = out / "demo.mp4"
    js = run.joint_states
    if js.stamp_ns.size < 2:
        raise DemoError(f"the bag {out / 'bag'} holds {js.stamp_ns.size} /joint_states; see {log_path}")
    start_ns, end_ns = int(js.stamp_ns.min()), int(js.stamp_ns.max())
    track = None
    if speech is not None and run.syllables.seq.size:
        seqs, starts = offline_syllable_starts(speech)
        audio_origin, deviation = run_analysis.audio_origin_ns(run.syllables.seq, run.syllables.start_ns, seqs, starts)
        start_ns = max(start_ns, audio_origin - round(VIDEO_LEAD_S * 1e9))
        track = write_aligned_audio(speech, (audio_origin - start_ns) / 1e9, (end_ns - start_ns) / 1e9,
                                    out / "audio_track.wav")
        extra_summary.update(audio_offset_in_video_s=(audio_origin - start_ns) / 1e9,
                             audio_origin_deviation_ms=deviation * 1e3, speech=str(speech))
    frames = render_video(run, video, start_ns, end_ns, args.fps, args.width, args.height, track)
    if track is not None:
        track.unlink()
    extra_summary.update(video_frames=frames, video_start_ros_ns=start_ns)
    extra_summary["video"] = str(video)
    from gesture_bringup.plot_run import plot_run

    zero_ns = audio_origin if audio_origin is not None else run.start_ns
    plot = plot_run(run, out / "plot.png", speech if audio_origin is not None else None, audio_origin,
                    x_range=((start_ns - zero_ns) / 1e9, (end_ns - zero_ns) / 1e9))
    extra_summary["plot"] = str(plot)
    # every streamed message as a stock joint_trajectory_controller with the shipped parameters would see it
    from motion_planner.jtc_bag_check import check_bag
    from motion_planner.jtc_conformance import JtcParameters

    controllers = share_dir() / "config" / "controllers" / "gesture_arm_controllers.yaml"
    jtc = check_bag(out / "bag", JtcParameters.from_controller_yaml(controllers))
    extra_summary["jtc_conformance"] = {"checked": jtc.checked, "rejected": jtc.rejected, "text": jtc.summary()}
    summary = summarise(run, extra_summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        summary = run_demo(args)
    except DemoError as error:
        print(f"[demo] error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before the graph ran (setting up, building the model) or while writing outputs
        print("[demo] error: interrupted", file=sys.stderr)
        return 130
    lat = summary["syllable_end_to_horizon_ms"]
    print(f"[demo] {summary['syllables']} syllables, {summary['horizons']} horizons; syllable end -> horizon "
          + (f"p50 {lat['p50']:.0f} ms, p99 {lat['p99']:.0f} ms" if lat["n"] else "(no syllables)"))
    if "audio_offset_in_video_s" in summary:
        print(f"[demo] speech starts {summary['audio_offset_in_video_s']:.3f} s into the video")
    print("[demo] JTC conformance " + summary["jtc_conformance"]["text"].replace("\n", "\n[demo] "))
    print(f"[demo] video: {summary['video']}\n[demo] bag:   {summary['bag']}\n[demo] plot:  {summary['plot']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
