"""Plot a pipeline run from its bag: prosody, predicted motion parameters and executed joint speed on one time axis.

    python -m gesture_bringup.plot_run BAG -o plot.png [--wav speech.wav --audio-origin-ns NS] [--title TEXT]

Three panels sharing the time axis (seconds from the start of the audio when its origin is known, else from
the first recorded stamp):

1. prosody: each syllable's mean intensity (dB) as a bar over [start, end], its mean F0 (Hz, right axis) as a
   dot at the peak, and the waveform underneath when ``--wav`` is given;
2. the model's prediction for the current grid step (Levine 2009, section 3.3): log velocity V and log
   displacement D (left axis), temporal extent T (s, right axis), as steps of 1/3 s;
3. the executed motion: the norm of the simulated arm joints' velocities (rad/s) from /joint_states, with a
   dotted line at each syllable end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import soundfile as sf

from gesture_bringup.run_analysis import NS_PER_S, RunData, current_step_prediction, joint_speed, load_run
from gesture_motion.body_parts import joint_groups


def arm_joints(names: tuple[str, ...]) -> list[str]:
    """The joints whose speed people read as gesturing (the behaviour benchmark's and the planner's strokes'
    arm joints, :func:`gesture_motion.body_parts.joint_groups`); all joints if none match."""
    return joint_groups(names)[0] or list(names)


def plot_run(run: RunData, output: Path, wav: Path | None = None, audio_origin_ns: int | None = None,
             title: str = "", x_range: tuple[float, float] | None = None) -> Path:
    zero_ns = audio_origin_ns if audio_origin_ns is not None else run.start_ns

    def seconds(ns: np.ndarray) -> np.ndarray:
        return (np.asarray(ns, dtype=np.int64) - zero_ns) / NS_PER_S

    fig, (ax_pros, ax_pred, ax_speed) = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True,
                                                       gridspec_kw={"height_ratios": [1.1, 1, 1]})
    syl = run.syllables
    if wav is not None and audio_origin_ns is not None:
        samples, rate = sf.read(wav, dtype="float64", always_2d=True)
        mono = samples.mean(axis=1)
        step = max(1, rate // 400)
        t = np.arange(0, mono.size, step) / rate
        envelope = np.abs(mono[::step])
        low = float(np.nanmin(syl.mean_intensity_db)) - 10 if syl.seq.size else 40.0
        ax_pros.fill_between(t, low, low + 25 * envelope / max(float(envelope.max()), 1e-9), color="0.85",
                             lw=0, label="waveform")
    if syl.seq.size:
        starts, ends = seconds(syl.start_ns), seconds(syl.end_ns)
        ax_pros.bar(starts, syl.mean_intensity_db - np.nanmin(syl.mean_intensity_db) + 5, width=ends - starts,
                    bottom=np.nanmin(syl.mean_intensity_db) - 5, align="edge", color="tab:blue", alpha=0.6,
                    edgecolor="tab:blue", label="syllable intensity (dB)")
        twin = ax_pros.twinx()
        twin.plot(seconds(syl.peak_ns), syl.mean_f0_hz, "o", color="tab:red", ms=4, label="syllable F0 (Hz)")
        twin.set_ylabel("F0 (Hz)", color="tab:red")
    ax_pros.set_ylabel("intensity (dB)", color="tab:blue")
    ax_pros.set_title(title or f"pipeline run {run.bag.name}: {syl.seq.size} syllables, "
                      f"{run.horizons.stamp_ns.size} horizons, {run.joint_states.stamp_ns.size} joint states")
    ax_pros.legend(loc="upper left", fontsize=8)

    steps_ns, prediction = current_step_prediction(run.horizons)
    if steps_ns.size:
        period = float(np.median(run.horizons.step_period_s))
        t_steps = np.r_[seconds(steps_ns), seconds(steps_ns[-1:]) + period]
        for column, label, color in ((2, "log velocity V", "tab:green"), (1, "log displacement D", "tab:purple")):
            ax_pred.stairs(prediction[:, column], t_steps, label=label, color=color, lw=2, baseline=None)
        twin_pred = ax_pred.twinx()
        twin_pred.stairs(prediction[:, 0], t_steps, color="tab:orange", lw=1.5, ls="--",
                         label="temporal extent T (s)", baseline=None)
        twin_pred.set_ylabel("T (s)", color="tab:orange")
        twin_pred.legend(loc="upper right", fontsize=8)
    ax_pred.set_ylabel("predicted (log SI)")
    ax_pred.legend(loc="upper left", fontsize=8)

    js = run.joint_states
    if js.stamp_ns.size:
        arms = arm_joints(js.names)
        ax_speed.plot(seconds(js.stamp_ns), joint_speed(js, arms), color="black", lw=1,
                      label=f"executed arm joint speed ({len(arms)} joints)")
    for end in seconds(syl.end_ns):
        ax_speed.axvline(end, color="tab:blue", lw=0.6, ls=":")
    ax_speed.set_ylabel("|joint velocity| (rad/s)")
    ax_speed.set_xlabel("time (s) from the start of the audio" if audio_origin_ns is not None
                        else "time (s) from the first recorded stamp")
    ax_speed.legend(loc="upper left", fontsize=8)
    for ax in (ax_pros, ax_pred, ax_speed):
        ax.grid(alpha=0.3)
    if x_range is not None:
        ax_speed.set_xlim(*x_range)
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("-o", "--output", type=Path, required=True, help="PNG to write")
    parser.add_argument("--wav", type=Path, help="the speech, drawn under the syllables (needs --audio-origin-ns)")
    parser.add_argument("--audio-origin-ns", type=int, help="ROS time (ns) of the audio's first sample")
    parser.add_argument("--title", default="")
    args = parser.parse_args(argv)
    from gesture_bag.bag_io import BagError

    try:
        run = load_run(args.bag)
    except BagError as error:
        print(f"plot_run: {error}", file=sys.stderr)
        return 2
    print(plot_run(run, args.output, args.wav, args.audio_origin_ns, args.title))
    return 0


if __name__ == "__main__":
    sys.exit(main())
