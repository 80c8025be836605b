"""Tiny WAV+BVH pairs written by the corpus tests: harmonic bursts as speech, the character swinging its arms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import soundfile as sf

from gesture_motion.bvh import write_bvh
from gesture_motion.character_skeleton import load_character_skeleton

SAMPLE_RATE = 16000


def speech_like(seconds: float, seed: int) -> np.ndarray:
    """Harmonic bursts of 120-180 Hz, 4 per second, with a pause in the middle: syllables for the analysis."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * SAMPLE_RATE)) / SAMPLE_RATE
    f0 = 120 + 60 * rng.random()
    voice = sum(np.sin(2 * np.pi * k * f0 * t) / k for k in range(1, 6))
    envelope = (np.sin(2 * np.pi * 4 * t) > 0.2) & ((t < seconds * 0.4) | (t > seconds * 0.6))
    return 0.3 * voice * envelope + 1e-4 * rng.standard_normal(t.size)


def character_motion(seconds: float, fps: float = 30.0):
    skeleton = load_character_skeleton()
    t = np.arange(round(seconds * fps)) / fps
    q = skeleton.angles_array({
        "left_shoulder_x": -1.2 + 0.2 * np.sin(2 * np.pi * 0.7 * t),
        "left_elbow": 1.0 + 0.5 * np.sin(2 * np.pi * 1.3 * t) ** 2,
        "right_elbow": 0.6 + 0.3 * np.sin(2 * np.pi * 0.9 * t),
        "abdomen_y": 0.05 * np.sin(2 * np.pi * 0.3 * t),
    }, len(t))
    return skeleton.motion(q, 1.0 / fps)


def make_pair(folder: Path, name: str, seconds: float = 3.0, bvh_seconds: float | None = None,
              wav_dir: str = "", bvh_dir: str = "", seed: int = 0) -> tuple[Path, Path]:
    wav = folder / wav_dir / f"{name}.wav"
    bvh = folder / bvh_dir / f"{name}.bvh"
    wav.parent.mkdir(parents=True, exist_ok=True)
    bvh.parent.mkdir(parents=True, exist_ok=True)
    sf.write(wav, speech_like(seconds, seed), SAMPLE_RATE, subtype="PCM_16")
    write_bvh(character_motion(seconds if bvh_seconds is None else bvh_seconds), bvh)
    return wav, bvh


def overlong_phase_motion(seconds: float, seed: int, fps: float = 30.0):
    """Arm bursts of 43 frames every 3 s, slowing down to their end, with a faint sway between them.

    With the segmenter's threshold fixed between sway and burst (``z_reference=0.5``) each burst is one
    gesture phase of 46 frames, one frame over the 45-frame maximum at 30 fps, whose deepest dip of z is its
    last frame: cutting there leaves the one-frame remainder of an over-long phase."""
    rng = np.random.default_rng(seed)
    skeleton = load_character_skeleton()
    active, period = 43, 90
    frames = np.arange(round(seconds * fps))
    phase = frames % period
    on = phase < active
    tau = np.where(on, phase, 0)
    amplitude = (0.4 + 0.3 * rng.random(frames.size // period + 1)[frames // period]) * (1 - 0.5 * tau / active) * on
    w = 2 * np.pi * 2 / active  # two whole swings per burst: the arms are back at rest when it ends
    q = skeleton.angles_array({
        "left_elbow": 1.0 + amplitude * np.sin(w * tau) + 0.003 * np.sin(0.5 * frames / fps),
        "right_elbow": 0.8 + amplitude * (1 - np.cos(w * tau)),
        "left_shoulder_x": -1.2 + 0.5 * amplitude * (1 - np.cos(w * tau)),
        "right_shoulder_x": -1.2 + 0.5 * amplitude * np.sin(w * tau),
    }, frames.size)
    return skeleton.motion(q, 1.0 / fps)


#: segmenter settings under which :func:`overlong_phase_motion` has its over-long phases
OVERLONG_SEGMENTER = {"z_reference": 0.5}


def make_overlong_pair(folder: Path, name: str, seconds: float, seed: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    sf.write(folder / f"{name}.wav", speech_like(seconds, seed), SAMPLE_RATE, subtype="PCM_16")
    write_bvh(overlong_phase_motion(seconds, seed), folder / f"{name}.bvh")
