"""A known ground-truth joint HMM for tests and benchmarks of the chapter-5 models.

A hidden Markov chain drives both streams: each state has a Gaussian over the motion
parameters y = (T, V, D, A, C) and a Gaussian over the prosody x = (F0, dF0/dt, I), in
plausible units (seconds, natural logs of SI quantities, Hz, Hz/s, dB). ``coupling`` in [0, 1]
scales how far apart the states' prosody means are relative to the prosody noise (0 = input
carries no information about the state). This is a test fixture, not the project's synthetic
corpus (which comes from the corpus tools).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_OUTPUT_CENTRE = np.array([0.6, -0.5, -1.6, 1.0, 0.5])
_OUTPUT_SPREAD = np.array([0.25, 0.6, 0.5, 0.7, 0.8])
_INPUT_CENTRE = np.array([160.0, 0.0, 62.0])
_INPUT_SPREAD = np.array([35.0, 120.0, 6.0])


@dataclass(frozen=True)
class GroundTruthHMM:
    """Parameters of the generating joint HMM."""

    startprob: FloatArray
    transmat: FloatArray
    output_means: FloatArray
    output_std: FloatArray
    input_means: FloatArray
    input_std: FloatArray

    @property
    def n_states(self) -> int:
        return int(self.startprob.shape[0])

    @classmethod
    def random(
        cls, n_states: int = 6, *, coupling: float = 1.0, stay: float = 0.75, seed: int = 0
    ) -> GroundTruthHMM:
        """A sticky chain whose states move mostly to the next state (a gesture-like rhythm)."""
        rng = np.random.default_rng(seed)
        transmat = np.full((n_states, n_states), (1.0 - stay) * 0.2 / max(n_states - 2, 1))
        for i in range(n_states):
            transmat[i, i] = stay
            transmat[i, (i + 1) % n_states] = (1.0 - stay) * 0.8
        transmat /= transmat.sum(axis=1, keepdims=True)
        output_means = _OUTPUT_CENTRE + _OUTPUT_SPREAD * rng.normal(size=(n_states, 5)) * 1.5
        input_means = _INPUT_CENTRE + coupling * _INPUT_SPREAD * rng.normal(size=(n_states, 3)) * 1.5
        return cls(
            startprob=np.full(n_states, 1.0 / n_states),
            transmat=transmat,
            output_means=output_means,
            output_std=np.broadcast_to(_OUTPUT_SPREAD * 0.35, (n_states, 5)).copy(),
            input_std=np.broadcast_to(_INPUT_SPREAD * 0.5, (n_states, 3)).copy(),
            input_means=input_means,
        )

    def sample(
        self, n_sequences: int, n_steps: int, seed: int = 1
    ) -> tuple[list[FloatArray], list[FloatArray], list[NDArray[np.int64]]]:
        """Lists of prosody x (T, 3), motion parameters y (T, 5) and hidden states (T,)."""
        rng = np.random.default_rng(seed)
        xs: list[FloatArray] = []
        ys: list[FloatArray] = []
        states: list[NDArray[np.int64]] = []
        cumulative = np.cumsum(self.transmat, axis=1)
        for _ in range(n_sequences):
            q = np.empty(n_steps, dtype=np.int64)
            q[0] = rng.choice(self.n_states, p=self.startprob)
            draws = rng.random(n_steps)
            for t in range(1, n_steps):
                q[t] = min(int(np.searchsorted(cumulative[q[t - 1]], draws[t])), self.n_states - 1)
            ys.append(self.output_means[q] + self.output_std[q] * rng.normal(size=(n_steps, 5)))
            xs.append(self.input_means[q] + self.input_std[q] * rng.normal(size=(n_steps, 3)))
            states.append(q)
        return xs, ys, states
