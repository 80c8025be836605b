"""Generator of the SYNTHETIC co-speech corpus: espeak-ng speech and character BVH driven by one hidden state.

Everything this module writes is SYNTHETIC (speech synthesiser + stochastic gesture model, not people);
the corpus ``manifest.yaml`` says ``synthetic: true``, the corpus cache inherits the flag, and the
directory's ``README.md`` says so. The model is described in ``docs/synthetic_corpus.md``.

Per file (one WAV+BVH pair of ``file_seconds``):

1. *speech* (:func:`synthesize_speech`): a discourse-state Markov chain (:mod:`.discourse`) draws one state
   per phrase; each phrase is a sentence of the split's topic (train: politics, test: acting, as in the
   report's data) or a backchannel, rendered as SSML whose pitch, range, rate, volume and emphasised words
   depend on the state, and spoken by espeak-ng with the file's voice. Phrases are separated by pauses
   (state-dependent) over a -60 dBFS noise floor. Each phrase's audio is analysed with
   :func:`prosody_audio.stream.analyze`; its syllables are ranked by prominence (z-scored intensity plus
   0.7 x z-scored F0 within the phrase) and the most prominent ones, as many as the phrase has emphasised
   words and at least 0.35 s apart, are the phrase's *stressed* syllables.
2. *motion* (:func:`synthesize_motion`): beats from two sources — *speech* beats, one per stressed
   syllable (probability by state) and per other prominent syllable (lower probability), the stroke
   ending on the syllable's intensity peak, amplitude and speed from the phrase's state and growing with
   the syllable's prominence; and *independent* beats, drawn the same way from an independent run of the
   discourse process (its own states, phrase times and syllables), unrelated to this file's speech.
   Each speech beat is kept with probability ``coupling``, each independent beat with probability
   ``1 - coupling``: coupling 1 is fully speech-driven, coupling 0 gives motion with the same statistics
   but independent of the speech. Beats become gesture units per hand (:mod:`.gestures`), plus head nods
   on beats, torso lean and torso and head turns toward the gesturing hand, a slow idle sway of trunk and
   head, and small arm tremor; angles are clipped to the URDF limits; the BVH is written on the character's
   skeleton at 30 fps.
3. with ``shuffle_pairs``, the motion of each file is made from another file's speech plan (a seeded
   derangement within the split): the control condition in which speech and motion come from different
   utterances.

Determinism: every random draw comes from ``numpy.random.default_rng([seed, split, file, stream])``, so
the same seed gives byte-identical files whatever the number of worker processes.
"""

from __future__ import annotations

import functools
import json
import math
import shutil
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf
import yaml

from gesture_model.synthetic.discourse import (
    GESTURE_STYLES,
    INITIAL,
    SPEECH_STYLES,
    STATE_NAMES,
    TRANSITIONS,
    DiscourseState,
    sample_phrase,
)
from gesture_model.synthetic.gestures import (
    Beat,
    cap_amplitude,
    nod_track,
    schedule_hand,
    trunk_tracks,
)
from gesture_model.synthetic.speech import DEFAULT_VOICES, check_voices, synthesize_ssml
from gesture_model.synthetic.text_bank import TOPICS
from gesture_motion.bvh import format_bvh
from gesture_motion.character_gestures import ARM_JOINTS, MIRROR
from gesture_motion.character_skeleton import (
    SKELETON_MAP_NAME,
    CharacterSkeleton,
    default_urdf_path,
    hinge_columns,
    load_character_skeleton,
)
from gesture_motion.keyframes import idle_track, render_keyframes
from prosody_audio.stream import analyze

GENERATOR_VERSION = "1"
SPLIT_IDS = {"train": 0, "test": 1}
_STREAM_SPEECH, _STREAM_MOTION, _STREAM_INDEPENDENT, _STREAM_SHUFFLE = 0, 1, 2, 3
#: minimum separation of two stressed syllables in a phrase, seconds
STRESS_SEPARATION_S = 0.35
#: how strongly a syllable's prominence scales its beat's amplitude (log-amplitude per unit prominence)
PROMINENCE_GAIN = 0.2


class SynthesisError(ValueError):
    """Bad generator settings or output directory (message says which)."""


@dataclass(frozen=True)
class SynthesisConfig:
    """Settings of the SYNTHETIC corpus (all recorded in its manifest)."""

    seed: int = 0
    train_minutes: float = 12.0
    test_minutes: float = 7.0
    #: length of each WAV+BVH pair, seconds (the split's minutes are divided into equal files)
    file_seconds: float = 60.0
    #: probability that a beat is timed to this file's speech (else it comes from an independent process)
    coupling: float = 0.8
    shuffle_pairs: bool = False
    voices: tuple[str, ...] = DEFAULT_VOICES
    fps: float = 30.0
    lead_in_s: float = 0.6
    noise_floor_dbfs: float = -60.0
    #: gain applied to espeak-ng's output (it peaks at full scale)
    speech_gain: float = 0.5
    #: RMS of the idle sway (trunk, neck) and of the arm tremor, rad
    idle_sway_rad: float = 0.02
    arm_tremor_rad: float = 0.008

    def validate(self) -> None:
        if not 0.0 <= self.coupling <= 1.0:
            raise SynthesisError(f"coupling must be in [0, 1], got {self.coupling}")
        for name in ("train_minutes", "test_minutes"):
            if not getattr(self, name) >= 0:
                raise SynthesisError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.train_minutes + self.test_minutes <= 0:
            raise SynthesisError("train_minutes + test_minutes must be positive")
        if not self.file_seconds >= 5.0:
            raise SynthesisError(f"file_seconds must be at least 5 s, got {self.file_seconds}")
        if not 10 <= self.fps <= 240:
            raise SynthesisError(f"fps must be in [10, 240], got {self.fps}")
        if not self.voices:
            raise SynthesisError("voices must not be empty")


@dataclass(frozen=True)
class FileSpec:
    split: str
    index: int
    name: str
    duration_s: float
    voice: str


def file_specs(config: SynthesisConfig) -> list[FileSpec]:
    """The files of both splits: each split's minutes in equal files of about ``file_seconds``, whole frames."""
    specs = []
    for split, minutes in (("train", config.train_minutes), ("test", config.test_minutes)):
        total = minutes * 60.0
        if total <= 0:
            continue
        n_files = max(1, round(total / config.file_seconds))
        frames = round(total * config.fps / n_files)
        for i in range(n_files):
            voice = config.voices[(i + 2 * SPLIT_IDS[split]) % len(config.voices)]
            specs.append(FileSpec(split, i, f"{split}_{i:03d}", frames / config.fps, voice))
    return specs


def _rng(config: SynthesisConfig, spec: FileSpec, stream: int) -> np.random.Generator:
    return np.random.default_rng([config.seed, SPLIT_IDS[spec.split], spec.index, stream])


# ------------------------------------------------------------------------------------------------ speech
def _zscore(values: np.ndarray) -> np.ndarray:
    finite = np.isfinite(values)
    out = np.zeros_like(values)
    if finite.sum() >= 2:
        spread = float(np.std(values[finite])) or 1.0
        out[finite] = (values[finite] - float(np.mean(values[finite]))) / spread
    return out


def stressed_syllables(peaks_s: np.ndarray, prominence: np.ndarray, n: int,
                       separation_s: float = STRESS_SEPARATION_S) -> np.ndarray:
    """Indices of the ``n`` most prominent syllables, greedily, at least ``separation_s`` apart."""
    chosen: list[int] = []
    for i in np.argsort(-prominence, kind="stable"):
        if len(chosen) == n:
            break
        if all(abs(peaks_s[i] - peaks_s[j]) >= separation_s for j in chosen):
            chosen.append(int(i))
    return np.array(sorted(chosen), dtype=int)


def _phrase_record(state: int, start: float, end: float, peaks: np.ndarray, prominence: np.ndarray,
                   stressed: np.ndarray, extra: Mapping[str, Any]) -> dict[str, Any]:
    flags = np.zeros(peaks.size, dtype=bool)
    flags[stressed] = True
    return {
        "state": STATE_NAMES[state],
        "start_s": round(start, 4),
        "end_s": round(end, 4),
        "syllable_peaks_s": [round(float(t), 4) for t in peaks],
        "prominence": [round(float(p), 4) for p in prominence],
        "stressed": [bool(f) for f in flags],
        **extra,
    }


def synthesize_speech(spec: FileSpec, config: SynthesisConfig) -> tuple[np.ndarray, int, list[dict[str, Any]]]:
    """The file's audio (mono float, espeak-ng's 22050 Hz) and its phrase plan (see module docstring)."""
    rng = _rng(config, spec, _STREAM_SPEECH)
    topic = TOPICS[spec.split]
    order = rng.permutation(len(topic))
    pieces: list[tuple[int, np.ndarray]] = []
    phrases: list[dict[str, Any]] = []
    sample_rate = 0
    t = config.lead_in_s
    state = int(rng.choice(3, p=INITIAL))
    n_sentences = 0
    while True:
        phrase = sample_phrase(DiscourseState(state), topic[order[n_sentences % len(order)]], rng)
        audio, sample_rate = synthesize_ssml(phrase.ssml, spec.voice)
        duration = audio.size / sample_rate
        if t + duration > spec.duration_s - 0.3:
            break
        if not SPEECH_STYLES[phrase.state].backchannel:
            n_sentences += 1
        syllables = analyze(audio, sample_rate).syllables
        peaks = np.array([s.peak_s for s in syllables]) + t
        intensity = np.array([s.mean_intensity_db for s in syllables])
        f0 = np.array([s.mean_f0_hz for s in syllables])
        prominence = _zscore(intensity) + 0.7 * _zscore(f0)
        stressed = stressed_syllables(peaks, prominence, len(phrase.emphasised))
        start = round(t * sample_rate)
        pieces.append((start, audio))
        phrases.append(_phrase_record(state, t, t + duration, peaks, prominence, stressed, {
            "text": phrase.text, "ssml": phrase.ssml, "emphasised_words": list(phrase.emphasised),
            "pitch_percent": phrase.pitch_percent, "range_percent": phrase.range_percent,
            "rate_percent": phrase.rate_percent, "volume_percent": phrase.volume_percent,
        }))
        t += duration + phrase.pause_after_s
        state = int(rng.choice(3, p=TRANSITIONS[state]))
    if sample_rate == 0:
        raise SynthesisError(f"{spec.name}: {spec.duration_s:.1f} s is too short for a single phrase")
    n_samples = round(spec.duration_s * sample_rate)
    samples = rng.standard_normal(n_samples) * 10 ** (config.noise_floor_dbfs / 20)
    for start, audio in pieces:
        samples[start : start + audio.size] += config.speech_gain * audio
    return np.clip(samples, -1.0, 1.0), sample_rate, phrases


def independent_timeline(duration_s: float, lead_in_s: float, rng: np.random.Generator) -> list[dict[str, Any]]:
    """Phrases of an independent run of the discourse process: states, times and syllables, no audio.

    Phrase lengths, syllable rates and pauses follow what espeak-ng produces for each state (measured on the
    generated speech: about 4-5 syllables per second, sentences of 2-4 s, backchannels under 1 s)."""
    lengths = {DiscourseState.CALM: (2.2, 4.0), DiscourseState.EMPHATIC: (1.8, 3.4), DiscourseState.RESTING: (0.4, 0.9)}
    phrases = []
    t = lead_in_s
    state = int(rng.choice(3, p=INITIAL))
    while True:
        st = DiscourseState(state)
        length = float(rng.uniform(*lengths[st]))
        if t + length > duration_s - 0.3:
            break
        gaps = rng.uniform(0.16, 0.30, size=int(length / 0.16) + 2)
        peaks = t + 0.08 + np.cumsum(gaps) - gaps[0]
        peaks = peaks[peaks < t + length - 0.05]
        prominence = rng.standard_normal(peaks.size)
        style = SPEECH_STYLES[st]
        n_stressed = int(rng.integers(style.emphasis_words[0], style.emphasis_words[1] + 1))
        stressed = stressed_syllables(peaks, prominence, n_stressed)
        phrases.append(_phrase_record(state, t, t + length, peaks, prominence, stressed, {}))
        t += length + float(rng.uniform(*style.pause_s))
        state = int(rng.choice(3, p=TRANSITIONS[state]))
    return phrases


# ------------------------------------------------------------------------------------------------ motion
def beats_from_phrases(phrases: Sequence[Mapping[str, Any]], rng: np.random.Generator, source: str,
                       velocity_limits: np.ndarray) -> list[Beat]:
    """Candidate beats of a phrase plan: one draw per syllable (stressed or prominent), style of its state."""
    beats = []
    for phrase in phrases:
        state = DiscourseState(STATE_NAMES.index(phrase["state"]))
        style = GESTURE_STYLES[state]
        for peak, prominence, stressed in zip(phrase["syllable_peaks_s"], phrase["prominence"], phrase["stressed"],
                                              strict=True):
            chance = style.beat_on_emphasis if stressed else (style.beat_on_prominent if prominence > 0 else 0.0)
            # the same number of draws for every syllable, so the random streams do not depend on the outcome
            draws = rng.random(4)
            spread = float(rng.standard_normal())
            if draws[0] >= chance:
                continue
            stroke_s = style.stroke_s[0] + draws[1] * (style.stroke_s[1] - style.stroke_s[0])
            hold_s = style.hold_s[0] + draws[2] * (style.hold_s[1] - style.hold_s[0])
            log_amp = (math.log(style.amplitude) + PROMINENCE_GAIN * float(np.clip(prominence, -2, 2))
                       + style.amplitude_log_sd * spread)
            amplitude = cap_amplitude(math.exp(log_amp), stroke_s, velocity_limits)
            # both hands, else the right (dominant) hand 70 % of the time
            one_hand = draws[3] >= style.both_hands
            hands = "both" if not one_hand else (
                "right" if draws[3] < style.both_hands + 0.7 * (1 - style.both_hands) else "left")
            beats.append(Beat(float(peak), amplitude, stroke_s, hold_s, hands, int(state), style.space_height,
                              style.nod_rad, source))
    return beats


@functools.lru_cache(maxsize=4)
def _character(urdf_path: str) -> tuple[CharacterSkeleton, np.ndarray]:
    """The skeleton and the rest pose (left-arm convention) from the URDF's rest-pose YAML."""
    skeleton = load_character_skeleton(urdf_path)
    rest_file = Path(urdf_path).with_name("gesture_humanoid_rest_pose.yaml")
    data = yaml.safe_load(rest_file.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not isinstance(data.get("rest_pose"), dict):
        raise SynthesisError(f"{rest_file}: expected a top-level 'rest_pose:' mapping")
    rest = np.array([float(data["rest_pose"].get(f"left_{j}", 0.0)) for j in ARM_JOINTS])
    return skeleton, rest


def synthesize_motion(
    phrases: Sequence[Mapping[str, Any]], spec: FileSpec, config: SynthesisConfig, urdf_path: str,
) -> tuple[str, dict[str, Any]]:
    """BVH text of the file's motion, made from ``phrases`` (this file's, or another's when shuffled), and the
    ground truth of the beats and phases."""
    skeleton, rest = _character(urdf_path)
    rng = _rng(config, spec, _STREAM_MOTION)
    velocity = np.array([skeleton.limits[f"left_{j}"].velocity for j in ARM_JOINTS])
    speech_beats = beats_from_phrases(phrases, rng, "speech", velocity)
    independent = independent_timeline(spec.duration_s, config.lead_in_s, _rng(config, spec, _STREAM_INDEPENDENT))
    independent_beats = beats_from_phrases(independent, rng, "independent", velocity)
    keep_speech = rng.random(len(speech_beats)) < config.coupling
    keep_independent = rng.random(len(independent_beats)) >= config.coupling
    candidates = [b for b, k in zip(speech_beats, keep_speech, strict=True) if k]
    candidates += [b for b, k in zip(independent_beats, keep_independent, strict=True) if k]
    candidates = sorted((b for b in candidates if b.apex_s < spec.duration_s - 1.0),
                        key=lambda b: (b.apex_s, b.source))

    n_frames = round(spec.duration_s * config.fps)
    times = np.arange(n_frames) / config.fps
    q = np.zeros((n_frames, len(skeleton.hinge_names)))
    phases = []
    kept_all: list[Beat] = []
    for hand, sign in (("left", np.ones(7)), ("right", MIRROR)):
        beats = [b for b in candidates if b.hands in (hand, "both")]
        keys, hand_phases, kept = schedule_hand(beats, rest, hand, rng, velocity)
        pose = render_keyframes(keys, rest, times)
        pose += np.stack([idle_track(n_frames, 1 / config.fps, config.arm_tremor_rad, rng, 0.15)
                          for _ in ARM_JOINTS], axis=1)
        q[:, hinge_columns(skeleton, [f"{hand}_{j}" for j in ARM_JOINTS])] = pose * sign
        phases += hand_phases
        kept_all += kept
    # a two-handed beat kept by both hands nods once
    kept_beats = sorted(set(kept_all), key=lambda b: (b.apex_s, b.source, b.amplitude, b.hands))
    nod_beats = kept_beats
    sway = {name: idle_track(n_frames, 1 / config.fps, config.idle_sway_rad, rng, 1.0)
            for name in ("abdomen_x", "abdomen_y", "abdomen_z", "neck_x", "neck_y", "neck_z")}
    sway["neck_y"] = sway["neck_y"] + nod_track(nod_beats, times)
    for name, track in trunk_tracks(nod_beats, times).items():
        sway[name] = sway[name] + track
    for name, track in sway.items():
        q[:, hinge_columns(skeleton, [name])[0]] = track
    q = skeleton.clip_to_limits(q, margin=0.005)
    motion = skeleton.motion(q, 1.0 / config.fps, source=f"{spec.name}.bvh")
    truth = {
        "beats": [{**{k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(b).items()},
                   "state": STATE_NAMES[b.state]} for b in kept_beats],
        "phases": [{**asdict(p), "start_s": round(p.start_s, 4), "end_s": round(p.end_s, 4)} for p in phases],
        "independent_phrases": independent,
    }
    return format_bvh(motion, precision=4), truth


# ------------------------------------------------------------------------------------------------ corpus
@dataclass(frozen=True)
class SynthesisResult:
    directory: Path
    files: tuple[str, ...]
    total_seconds: float
    details: Mapping[str, Any] = field(default_factory=dict)


def _speech_job(args: tuple[FileSpec, SynthesisConfig, str]) -> list[dict[str, Any]]:
    spec, config, out = args
    samples, rate, phrases = synthesize_speech(spec, config)
    sf.write(Path(out) / "wav" / f"{spec.name}.wav", samples, rate, subtype="PCM_16")
    return phrases


def _motion_job(args: tuple[list[dict[str, Any]], FileSpec, SynthesisConfig, str, str]) -> dict[str, Any]:
    phrases, spec, config, out, urdf_path = args
    text, truth = synthesize_motion(phrases, spec, config, urdf_path)
    (Path(out) / "bvh" / f"{spec.name}.bvh").write_text(text, encoding="utf-8")
    return truth


def derangement(n: int, rng: np.random.Generator) -> np.ndarray:
    """A permutation of range(n) with no fixed point (n >= 2): a random cyclic shift of a random order."""
    order = rng.permutation(n)
    shift = int(rng.integers(1, n))
    result = np.empty(n, dtype=int)
    result[order] = order[(np.arange(n) + shift) % n]
    return result


def _prepare_directory(out: Path) -> None:
    """Create ``out``; refuse to write into a non-empty directory that is not a synthetic corpus."""
    if out.exists():
        manifest = out / "manifest.yaml"
        if any(out.iterdir()):
            try:
                synthetic = bool(yaml.safe_load(manifest.read_text(encoding="utf-8")).get("synthetic"))
            except (OSError, yaml.YAMLError, AttributeError):
                synthetic = False
            if not synthetic:
                raise SynthesisError(f"{out}: not empty and not a synthetic corpus (no manifest.yaml with "
                                     "'synthetic: true'); choose another directory")
        for sub in ("wav", "bvh", "truth"):
            if (out / sub).is_dir():
                shutil.rmtree(out / sub)
    for sub in ("wav", "bvh", "truth"):
        (out / sub).mkdir(parents=True, exist_ok=True)


def _dump_json(value: Any) -> str:
    return json.dumps(value, indent=1, sort_keys=True) + "\n"


def generate_corpus(out_dir: str | Path, config: SynthesisConfig | None = None, jobs: int = 2,
                    progress: Callable[[str], None] | None = None, urdf_path: str | Path | None = None,
                    ) -> SynthesisResult:
    """Write the SYNTHETIC corpus to ``out_dir``: ``wav/``, ``bvh/``, ``truth/`` (generator ground truth as
    JSON), ``manifest.yaml`` (``synthetic: true``, splits, voices, settings) and ``README.md``."""
    config = config or SynthesisConfig()
    config.validate()
    check_voices(config.voices)
    say = progress or (lambda _message: None)
    out = Path(out_dir)
    urdf = str(Path(urdf_path) if urdf_path is not None else default_urdf_path())
    specs = file_specs(config)
    if config.shuffle_pairs:
        for split in SPLIT_IDS:
            if sum(s.split == split for s in specs) == 1:
                raise SynthesisError(f"--shuffle-pairs needs at least 2 files in the {split} split; lower "
                                     "--file-seconds")
    _prepare_directory(out)
    say(f"synthesising {len(specs)} files ({sum(s.duration_s for s in specs) / 60:.1f} min) with {jobs} process(es)")

    def run(function: Callable[[Any], Any], tasks: list[Any]) -> list[Any]:
        if jobs > 1 and len(tasks) > 1:
            with ProcessPoolExecutor(max_workers=min(jobs, len(tasks))) as pool:
                return list(pool.map(function, tasks))
        return [function(t) for t in tasks]

    plans = run(_speech_job, [(s, config, str(out)) for s in specs])
    say("speech done; generating motion")
    sources = list(range(len(specs)))
    if config.shuffle_pairs:
        for split in SPLIT_IDS:
            members = [i for i, s in enumerate(specs) if s.split == split]
            if len(members) >= 2:
                rng = np.random.default_rng([config.seed, SPLIT_IDS[split], 0, _STREAM_SHUFFLE])
                for i, j in zip(members, derangement(len(members), rng), strict=True):
                    sources[i] = members[int(j)]
    truths = run(_motion_job, [(plans[sources[i]], s, config, str(out), urdf) for i, s in enumerate(specs)])

    for i, (spec, truth) in enumerate(zip(specs, truths, strict=True)):
        record = {
            "SYNTHETIC": True,
            "name": spec.name, "split": spec.split, "voice": spec.voice, "duration_s": spec.duration_s,
            "speech_phrases": plans[i],
            "motion_made_from_speech_of": specs[sources[i]].name,
            **truth,
        }
        (out / "truth" / f"{spec.name}.json").write_text(_dump_json(record), encoding="utf-8")
    generator = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(config).items()}
    generator["version"] = GENERATOR_VERSION
    manifest = {
        "synthetic": True,
        "description": "SYNTHETIC co-speech corpus: espeak-ng speech and character motion from the stochastic "
                       "model of gesture_model.synthetic (docs/synthetic_corpus.md). Not recordings of people.",
        "skeleton": SKELETON_MAP_NAME,
        "generator": generator,
        "pairs": [{"name": s.name, "wav": f"wav/{s.name}.wav", "bvh": f"bvh/{s.name}.bvh", "split": s.split,
                   "speaker": s.voice} for s in specs],
    }
    (out / "manifest.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False, width=120), encoding="utf-8")
    (out / "README.md").write_text(_readme(config, specs), encoding="utf-8")
    total = sum(s.duration_s for s in specs)
    return SynthesisResult(out, tuple(s.name for s in specs), total)


def _readme(config: SynthesisConfig, specs: Sequence[FileSpec]) -> str:
    minutes = {split: sum(s.duration_s for s in specs if s.split == split) / 60 for split in SPLIT_IDS}
    return f"""# SYNTHETIC co-speech corpus

**This corpus is SYNTHETIC.** The speech is espeak-ng reading SSML; the motion is generated by the
stochastic gesture model of `gesture_model.synthetic` on the project's character (`urdf/gesture_humanoid.urdf`,
BVH skeleton `{SKELETON_MAP_NAME}`). Nothing here was recorded from people. Any number computed on it says how
well a model recovers *this generator's* speech-motion coupling, not how people gesture. The generative model
and how it compares with real conversation: `docs/synthetic_corpus.md`.

- train: {minutes['train']:.2f} min in {sum(s.split == 'train' for s in specs)} files (topic: politics);
  test: {minutes['test']:.2f} min in {sum(s.split == 'test' for s in specs)} files (topic: acting)
- voices: {', '.join(config.voices)}
- seed {config.seed}, coupling {config.coupling:g}, shuffled pairs: {'yes (control)' if config.shuffle_pairs else 'no'}
- layout: `wav/X.wav` + `bvh/X.bvh` ({config.fps:g} fps), `manifest.yaml` (synthetic: true, splits, speakers,
  generator settings), `truth/X.json` (the generator's hidden states, phrases, SSML, stressed syllables,
  beats and gesture phases)

Regenerate with `gesture-corpus synth OUT_DIR --seed {config.seed} --train-minutes {config.train_minutes:g} \\
--test-minutes {config.test_minutes:g} --coupling {config.coupling:g} --file-seconds {config.file_seconds:g}\\
{' --shuffle-pairs' if config.shuffle_pairs else ''}` (same seed, same bytes); ingest with
`gesture-corpus build OUT_DIR`.
"""
