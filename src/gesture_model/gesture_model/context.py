"""Input context window C_x(t) = {x_t, x_{t-1}, ..., x_{t-c_x+1}} (Levine 2009, sections 5.1 and 5.2).

The stacked input observation of step t is ``[x_t, x_{t-1}, ..., x_{t-c_x+1}]`` (newest first).
Before the first step the window is padded by repeating x_0, so the offline stacking and the
online buffer give identical vectors from step 0 on.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

MAX_CONTEXT = 5


def check_context(context: int) -> int:
    """Validate an input-context size c_x (1..5 as in Table 6.1)."""
    if not isinstance(context, int | np.integer) or not 1 <= int(context) <= MAX_CONTEXT:
        raise ValueError(f"input context c_x must be an integer in 1..{MAX_CONTEXT}, got {context!r}")
    return int(context)


def stack_context(x: NDArray[np.float64], context: int) -> NDArray[np.float64]:
    """Stack a (T, d) sequence into (T, d * c_x) context vectors, newest step first, start padded."""
    context = check_context(context)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"stack_context: expected a non-empty (T, d) array, got shape {x.shape}")
    padded = np.concatenate([np.repeat(x[:1], context - 1, axis=0), x], axis=0)
    n_steps = x.shape[0]
    lags = [padded[context - 1 - lag : context - 1 - lag + n_steps] for lag in range(context)]
    return np.concatenate(lags, axis=1)


class ContextBuffer:
    """Online counterpart of :func:`stack_context`: push x_t, read the stacked window."""

    def __init__(self, n_features: int, context: int) -> None:
        self.n_features = n_features
        self.context = check_context(context)
        self._window = np.zeros(n_features * self.context)
        self._empty = True

    def reset(self) -> None:
        self._empty = True

    def copy(self) -> ContextBuffer:
        twin = ContextBuffer(self.n_features, self.context)
        twin._window[:] = self._window
        twin._empty = self._empty
        return twin

    def push(self, x_t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Add the newest step and return the stacked window (a view; copy it to keep it)."""
        d = self.n_features
        if self._empty:
            self._window[:] = np.tile(x_t, self.context)
            self._empty = False
        else:
            self._window[d:] = self._window[:-d].copy()
            self._window[:d] = x_t
        return self._window
