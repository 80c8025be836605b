"""Distance between animation segments D(i, j) and the successor matrix S (Levine 2009, 7.2-7.3).

Section 7.3: "Segments are compared according to a three-part distance function that takes into
account length, starting pose, and a fixed-size 'summary' of the dynamics of the segment. The
'summary' represents some measure of velocity and maximum and average displacement along each of the
axes for each hand, organized into three six dimensional vectors. Each vector is rescaled to a
logarithmic scale ... To compare two summaries, the sum of the distances between the three vectors is
used." Here, for segment i with hand positions p (n, 6) (left xyz, right xyz, heading-normalised):

* ``velocity``          per axis, mean of |p_k - p_{k-1}| / dt                  (m/s)
* ``max_displacement``  per axis, max_k |p_k - p_1|                             (m)
* ``mean_displacement`` per axis, mean_k |p_k - p_1|                            (m)

"Rescaled to a logarithmic scale" is read as rescaling each *6-D vector's length* while keeping its
direction, ``x -> x / |x| * log(1 + |x| / s)`` (s = 0.05 m/s for velocity, 0.02 m for displacement):
the report's argument for 6-D vectors (a 3-D vector per hand would weigh the unused hand's small
motions too heavily) only holds if the log applies to a vector norm, not per component.

The starting pose is each mapped joint's world rotation at the first frame, as a flattened rotation
matrix scaled by ``sqrt(u_j / sum u) / sqrt(2)``: the Euclidean distance of two such vectors is the
u-weighted RMS of ``2 sqrt(2) sin(theta_j / 2) / sqrt(2)``, i.e. about the RMS joint angle (rad) for
small angles, and it is free of the quaternion sign ambiguity.

    D(i, j) = w_length |T_i - T_j| / m_length + w_pose |pose_i - pose_j| / m_pose
              + w_summary (|v_i - v_j| + |M_i - M_j| + |A_i - A_j|) / m_summary

The normalisers m_* are the medians of each term over random pairs of the library (computed once),
so with the default weights of 1 each part counts equally whatever the corpus and units.

Successor matrix (section 7.2): ``S_ij = D(i, preceding(j)) + D(following(i), j)``. When j has no
predecessor or i no follower (first/last segment of a take) the missing term is the library's median
distance ``D_median``: such a transition is treated as neither good nor bad. ``S[i, following(i)]``
is 0, so natural continuations are free. For large libraries S (N^2) is not stored:
:meth:`SegmentDistance.successor_row` computes one row in O(N) from two distance rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motion_planner.segment_library import SegmentLibrary

#: scales s of the log rescaling x -> x/|x| log(1 + |x|/s)
VELOCITY_SCALE_M_S = 0.05
DISPLACEMENT_SCALE_M = 0.02


def log_rescale(vectors: np.ndarray, scale: float) -> np.ndarray:
    """Rescale each row's length to ``log(1 + |x| / scale)``, keeping its direction (section 7.3)."""
    norms = np.linalg.norm(vectors, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(norms > 0, np.log1p(norms / scale) / norms, 0.0)
    return np.asarray(vectors * factor)


@dataclass(frozen=True)
class SegmentSummary:
    """Section 7.3's per-segment summary, one row per segment."""

    #: (N,) segment length in seconds
    length_s: np.ndarray
    #: (N, 9K) weighted flattened world rotation matrices at the first frame
    start_pose: np.ndarray
    #: (N, 6) each: log-rescaled velocity, maximum displacement and average displacement per axis
    log_velocity: np.ndarray
    log_max_displacement: np.ndarray
    log_mean_displacement: np.ndarray


def summarize(library: SegmentLibrary) -> SegmentSummary:
    """Compute :class:`SegmentSummary` for every segment of ``library``."""
    n = library.n_segments
    velocity = np.zeros((n, 6))
    max_disp = np.zeros((n, 6))
    mean_disp = np.zeros((n, 6))
    starts, counts = library.frame_start, library.frame_count
    for i in range(n):
        p = library.hand_positions[starts[i] : starts[i] + counts[i]]
        offsets = np.abs(p - p[0])
        max_disp[i] = offsets.max(axis=0)
        mean_disp[i] = offsets.mean(axis=0)
        if len(p) > 1:
            velocity[i] = np.abs(np.diff(p, axis=0)).mean(axis=0) / library.frame_time
    weights = np.asarray(library.joint_weights, dtype=float)
    weights = weights / weights.sum() if weights.sum() > 0 else np.full(len(weights), 1.0 / len(weights))
    from scipy.spatial.transform import Rotation

    first = library.world_rotations[starts]  # (N, K, 4)
    matrices = Rotation.from_quat(first.reshape(-1, 4)).as_matrix().reshape(n, len(weights), 9)
    pose = (matrices * (np.sqrt(weights) / np.sqrt(2.0))[None, :, None]).reshape(n, -1)
    return SegmentSummary(
        length_s=library.duration_s,
        start_pose=pose,
        log_velocity=log_rescale(velocity, VELOCITY_SCALE_M_S),
        log_max_displacement=log_rescale(max_disp, DISPLACEMENT_SCALE_M),
        log_mean_displacement=log_rescale(mean_disp, DISPLACEMENT_SCALE_M),
    )


@dataclass(frozen=True)
class DistanceWeights:
    """Relative weights of the three parts of D (each part is first divided by its library median)."""

    length: float = 1.0
    pose: float = 1.0
    summary: float = 1.0


class SegmentDistance:
    """D(i, j) of section 7.3 and rows of the successor matrix S of section 7.2 (see module docstring)."""

    def __init__(self, library: SegmentLibrary, weights: DistanceWeights | None = None,
                 n_calibration_pairs: int = 20000, seed: int = 0) -> None:
        self.library = library
        self.weights = weights or DistanceWeights()
        self.summary = summarize(library)
        s = self.summary
        self._length = s.length_s.astype(float)
        self._pose = np.asarray(s.start_pose, dtype=float)
        self._dyn = np.stack([s.log_velocity, s.log_max_displacement, s.log_mean_displacement], axis=1)  # (N,3,6)
        # The row path (distance_rows) reads the whole library once per row: float32, features along rows
        # and segments contiguous along columns, so every operation streams (N,) vectors and the two row
        # products are (rows x F) @ (F x N) matrix products. The pose product is memory-bound (10,000 x 135
        # float32, 5.4 MB: 0.34 ms for two rows on this machine); the float32 rounding (~1e-3 rad of pose
        # angle) is far below the pose differences that decide a successor.
        self._length32 = self._length.astype(np.float32)
        self._pose_t = np.ascontiguousarray(self._pose.T, dtype=np.float32)  # (9K, N)
        self._pose_sq = np.einsum("ij,ij->i", self._pose, self._pose).astype(np.float32)  # (N,)
        self._dyn32 = self._dyn.astype(np.float32)
        self._dyn_t = np.ascontiguousarray(self._dyn32.reshape(len(self._dyn), 18).T)  # (18, N)
        self._dyn_sq_t = np.ascontiguousarray(np.einsum("nvk,nvk->vn", self._dyn32, self._dyn32))  # (3, N)
        n = library.n_segments
        rng = np.random.default_rng(seed)
        a = rng.integers(0, n, n_calibration_pairs)
        b = rng.integers(0, n, n_calibration_pairs)
        keep = a != b
        a, b = (a[keep], b[keep]) if np.any(keep) else (a, b)
        terms = self._terms(a, b)
        # medians of each part over random pairs; a degenerate (constant) part keeps scale 1
        self.part_medians = tuple(float(np.median(t)) if np.median(t) > 0 else 1.0 for t in terms)
        self.median_distance = float(np.median(self._combine(*terms))) if n > 1 else 1.0
        if not self.median_distance > 0:
            self.median_distance = 1.0
        self._prec = library.preceding
        self._foll = library.following
        self._prec_index = np.maximum(self._prec, 0)
        self._no_prec = self._prec < 0

    def _terms(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        length = np.abs(self._length[a] - self._length[b])
        pose = np.linalg.norm(self._pose[a] - self._pose[b], axis=-1)
        dyn = np.linalg.norm(self._dyn[a] - self._dyn[b], axis=-1).sum(axis=-1)
        return length, pose, dyn

    def _combine(self, length: np.ndarray, pose: np.ndarray, dyn: np.ndarray) -> np.ndarray:
        w, m = self.weights, self.part_medians
        return np.asarray(w.length * length / m[0] + w.pose * pose / m[1] + w.summary * dyn / m[2])

    def distance(self, i: int, j: int) -> float:
        """D(i, j) for one pair."""
        return float(self._combine(*self._terms(np.array([i]), np.array([j])))[0])

    def distance_rows(self, rows: list[int]) -> np.ndarray:
        """(len(rows), N) D(i, j) for the given i and every j, in one pass over the library (float32).

        Euclidean distances use ``|a - b|^2 = |a|^2 + |b|^2 - 2 a.b`` so the library is read by two
        matrix products (pose features, and the three 6-D summaries via a block-diagonal matrix).
        :meth:`distance` is the direct (float64) evaluation of the same D.
        """
        idx = np.asarray(rows, dtype=np.intp)
        m = len(idx)
        n = self._length32.shape[0]
        length = np.abs(self._length32[None, :] - self._length32[idx, None])
        pose_sq = self._pose_t[:, idx].T @ self._pose_t  # (m, N) gram, then |a|^2 + |b|^2 - 2 a.b in place
        pose_sq *= -2.0
        pose_sq += self._pose_sq[None, :]
        pose_sq += self._pose_sq[idx, None]
        pose = np.sqrt(np.maximum(pose_sq, 0.0, out=pose_sq), out=pose_sq)
        # block-diagonal (3m, 18): row (r, v) holds summary vector v of row r in its 6 entries
        blocks = np.zeros((m, 3, 3, 6), dtype=np.float32)
        for v in range(3):
            blocks[:, v, v, :] = self._dyn32[idx, v]
        dyn_sq = (blocks.reshape(3 * m, 18) @ self._dyn_t).reshape(m, 3, n)
        dyn_sq *= -2.0
        dyn_sq += self._dyn_sq_t[None, :, :]
        dyn_sq += self._dyn_sq_t[:, idx].T[:, :, None]
        dyn = np.sqrt(np.maximum(dyn_sq, 0.0, out=dyn_sq), out=dyn_sq).sum(axis=1)
        out = self._combine(length, pose, dyn)
        out[np.arange(m), idx] = 0.0
        return out

    def distance_row(self, i: int) -> np.ndarray:
        """(N,) D(i, j) for every j."""
        return self.distance_rows([i])[0]

    def successor_row(self, i: int) -> np.ndarray:
        """(N,) S_ij = D(i, preceding(j)) + D(following(i), j) for every j (section 7.2)."""
        f = int(self._foll[i])
        rows = self.distance_rows([i, f] if f >= 0 else [i])
        d_i = rows[0]
        first = d_i[self._prec_index]
        first[self._no_prec] = self.median_distance
        if f >= 0:
            first += rows[1]
        else:
            first += np.float32(self.median_distance)
        return first

    def successor_matrix(self, max_segments: int = 4000) -> np.ndarray:
        """The full (N, N) S, float32, for libraries up to ``max_segments`` (else use successor_row)."""
        n = self.library.n_segments
        if n > max_segments:
            raise ValueError(f"successor_matrix: {n} segments would need {4 * n * n / 1e6:.0f} MB; "
                             f"use successor_row(i) (or raise max_segments)")
        dist = np.vstack([self.distance_rows(list(range(a, min(a + 256, n)))) for a in range(0, n, 256)])
        dist = dist.astype(np.float32)
        prec_col = np.where(self._prec >= 0, 0, 1).astype(bool)
        first = np.where(prec_col[None, :], np.float32(self.median_distance), dist[:, np.maximum(self._prec, 0)])
        foll_row = np.where(self._foll >= 0, 0, 1).astype(bool)
        second = np.where(foll_row[:, None], np.float32(self.median_distance), dist[np.maximum(self._foll, 0), :])
        return np.asarray(first + second, dtype=np.float32)
