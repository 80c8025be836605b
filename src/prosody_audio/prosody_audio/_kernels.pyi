# Types of the compiled module built from _kernels.c (see there and pitch.py for the meaning).
import numpy as np

def pick_candidates(r: np.ndarray, n_lags: int, freq_out: np.ndarray, strength_out: np.ndarray, rows: np.ndarray,
                    lo: int, hi: int, threshold: float, octave_cost: float, floor_lag_ratio: float, slots: int,
                    sinc_table: np.ndarray, sinc_steps: int, sinc_depth: int, max_lag: int, sample_rate: float,
                    ceiling: float) -> None: ...
def pick_row_lists(r: np.ndarray, lo: int, hi: int, threshold: float, octave_cost: float, floor_lag_ratio: float,
                   slots: int, sinc_table: np.ndarray, sinc_steps: int, sinc_depth: int, max_lag: int,
                   sample_rate: float, ceiling: float) -> tuple[list[float], list[float]]: ...
def path_step(score: list[float], log_prev: list[float], delta_cur: list[float], log_cur: list[float], jump: float,
              vuv: float, normalize: bool) -> tuple[list[float], list[int]]: ...
def live_states(score: list[float], log_f: list[float], vuv: float, jump: float, max_transition: float,
                log_lo: float, log_hi: float) -> list[int]: ...
