"""Speed benchmark of the chapter-5 models (issue: training <= 60 s in total, online step p99 <= 200 us).

Run:  .venv/bin/python bench/bench_models.py  [--seed N] [--steps 5000]

Data: 12 minutes at 3 steps/s (2160 steps, 12 utterances of 60 s) sampled from a synthetic
ground-truth joint HMM generated inside this script (gesture_model.models.synthetic_hmm), not
from a real corpus. Every variant uses the report's sizes (48 continuous states; 32 states,
32 output and 64 input clusters for the discrete models) and c_x = 3. One tiny warm-up fit per
class runs first so library loading is not charged to the first model. Exits 1 if a floor is missed.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

from gesture_model.inference import OnlineDecoder
from gesture_model.models import (
    ContinuousCRF,
    DiscreteCRF,
    DiscreteJointHMM,
    DiscreteRemappedHMM,
    GestureModel,
    JointGaussianHMM,
    RemappedGaussianHMM,
)
from gesture_model.models.synthetic_hmm import GroundTruthHMM

TRAIN_FLOOR_S = 60.0
STEP_P99_FLOOR_US = 200.0
STEPS_PER_SECOND = 3
UTTERANCE_S = 60
TRAIN_MINUTES = 12

VARIANTS: list[tuple[str, type[GestureModel], dict]] = [
    ("Discrete Joint HMM", DiscreteJointHMM, {}),
    ("Discrete Remapped HMM", DiscreteRemappedHMM, {}),
    ("CRF with Discrete Features", DiscreteCRF, {}),
    ("Continuous Joint HMM", JointGaussianHMM, {}),
    ("Cont. Entropic Joint HMM", JointGaussianHMM, {"entropic_prior": True}),
    ("Continuous Remapped HMM", RemappedGaussianHMM, {}),
    ("Cont. Entropic Remapped HMM", RemappedGaussianHMM, {"entropic_prior": True}),
    ("CRF with Continuous Features", ContinuousCRF, {}),
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=5000, help="online steps timed per mode")
    args = parser.parse_args()

    n_utterances = TRAIN_MINUTES * 60 // UTTERANCE_S
    steps = UTTERANCE_S * STEPS_PER_SECOND
    truth = GroundTruthHMM.random(12, seed=args.seed)
    xs, ys, _ = truth.sample(n_utterances, steps, seed=args.seed + 1)
    x_stream, _, _ = truth.sample(1, args.steps, seed=args.seed + 2)
    print(f"bench_models: {platform.python_version()} on {platform.machine()}, {os.cpu_count()} cores")
    print(
        f"data: SYNTHETIC, sampled from a 12-state ground-truth joint HMM generated in this script "
        f"(seed {args.seed}); {n_utterances} utterances x {steps} steps = {n_utterances * steps} steps "
        f"= {n_utterances * steps / STEPS_PER_SECOND / 60:.0f} min at {STEPS_PER_SECOND} steps/s; c_x = 3"
    )

    small_x, small_y, _ = truth.sample(2, 60, seed=99)
    for _, cls, params in VARIANTS:  # warm-up: imports, BLAS/threadpool start-up
        cls(**{**params, **_tiny(cls)}).fit(small_x, small_y)

    print("\ntraining time")
    total = 0.0
    fitted: dict[str, GestureModel] = {}
    for name, cls, params in VARIANTS:
        model = cls(**params)
        start = time.perf_counter()
        model.fit(xs, ys)
        elapsed = time.perf_counter() - start
        total += elapsed
        fitted[name] = model
        iterations = getattr(model, "n_iter_", None)
        detail = f"{iterations} EM iterations" if iterations is not None else "crfsuite L-BFGS"
        print(f"  {name:<30s} {elapsed:7.2f} s   ({_size(model)}, {detail})")
    train_ok = total <= TRAIN_FLOOR_S
    print(f"  {'total':<30s} {total:7.2f} s   floor <= {TRAIN_FLOOR_S:.0f} s: {'PASS' if train_ok else 'FAIL'}")

    print(f"\nonline step (OnlineDecoder.step, Continuous Remapped HMM, 48 states, {args.steps} steps)")
    model = fitted["Continuous Remapped HMM"]
    step_ok = True
    for mode in ("alpha", "gamma", "alpha_gamma"):
        durations = _time_steps(OnlineDecoder(model, mode=mode), x_stream[0])
        p50, p99 = np.percentile(durations, [50, 99])
        ok = p99 <= STEP_P99_FLOOR_US
        step_ok &= ok
        print(
            f"  mode={mode:<12s} p50 {p50:6.1f} us   p99 {p99:6.1f} us   max {durations.max():7.1f} us   "
            f"floor p99 <= {STEP_P99_FLOOR_US:.0f} us: {'PASS' if ok else 'FAIL'}"
        )
    for other in ("Continuous Joint HMM", "Discrete Remapped HMM"):
        durations = _time_steps(OnlineDecoder(fitted[other], mode="alpha"), x_stream[0])
        p50, p99 = np.percentile(durations, [50, 99])
        print(f"  {other} ({_size(fitted[other])}), mode=alpha: p50 {p50:6.1f} us   p99 {p99:6.1f} us")
    decoder = OnlineDecoder(model, mode="alpha")
    decoder.step(x_stream[0][0])
    horizon_us = np.empty(1000)
    for k in range(horizon_us.size):
        start_ns = time.perf_counter_ns()
        decoder.predict_horizon(9)
        horizon_us[k] = (time.perf_counter_ns() - start_ns) / 1e3
    print(f"  predict_horizon(9 steps = 3 s): p50 {np.percentile(horizon_us, 50):6.1f} us   "
          f"p99 {np.percentile(horizon_us, 99):6.1f} us")
    return 0 if train_ok and step_ok else 1


def _time_steps(decoder: OnlineDecoder, stream: np.ndarray) -> np.ndarray:
    """Wall time of each OnlineDecoder.step in microseconds."""
    durations = np.empty(stream.shape[0])
    for t, x_t in enumerate(stream):
        start_ns = time.perf_counter_ns()
        decoder.step(x_t)
        durations[t] = (time.perf_counter_ns() - start_ns) / 1e3
    return durations


def _tiny(cls: type[GestureModel]) -> dict:
    if cls in (DiscreteJointHMM, DiscreteRemappedHMM):
        return {"n_states": 3, "n_output_clusters": 4, "n_input_clusters": 4, "n_iter": 2}
    if cls in (DiscreteCRF,):
        return {"n_output_clusters": 4, "n_input_clusters": 4, "max_iterations": 2}
    if cls is ContinuousCRF:
        return {"n_output_clusters": 4, "max_iterations": 2}
    return {"n_states": 3, "n_iter": 2}


def _size(model: GestureModel) -> str:
    params = model.get_params()
    if "n_states" in params:
        return f"{params['n_states']} states"
    return f"{params['n_output_clusters']} labels"


if __name__ == "__main__":
    sys.exit(main())
