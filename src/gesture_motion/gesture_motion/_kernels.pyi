# Types of the compiled module built from _kernels.c (see there and limits.LimitsFilter for the meaning).
import numpy as np

def track(targets: np.ndarray, feed_forward: np.ndarray, speeds: np.ndarray, lower: np.ndarray, upper: np.ndarray,
          velocity: np.ndarray, acceleration: np.ndarray, dt: float, q: np.ndarray, v: np.ndarray,
          positions: np.ndarray, velocities: np.ndarray) -> None: ...
def brake(lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, dt: float,
          q: np.ndarray, v: np.ndarray) -> None: ...
