"""Vector quantisation for the discrete models (Levine 2009, sections 5.2 and 5.3).

"The discrete observation model clusters the input and output into a fixed number of
clusters": k-means (scikit-learn) on the normalised features. An output cluster is
represented by its centroid and its per-parameter within-cluster variance in the original
units, so discrete models can report output moments like the continuous ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from sklearn.cluster import KMeans

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def fit_kmeans(data: FloatArray, n_clusters: int, random_state: int | None) -> tuple[FloatArray, IntArray]:
    """Centroids (K, d) and labels (T,) of k-means on ``data`` (T, d)."""
    if data.shape[0] < n_clusters:
        raise ValueError(f"{data.shape[0]} training steps are fewer than the {n_clusters} clusters requested")
    kmeans = KMeans(n_clusters=n_clusters, n_init=3, random_state=random_state).fit(data)
    return np.asarray(kmeans.cluster_centers_, dtype=float), np.asarray(kmeans.labels_, dtype=np.int64)


def nearest_cluster(centroids: FloatArray, data: FloatArray) -> IntArray:
    """Index of the nearest centroid (squared Euclidean) for each row of ``data``."""
    distances = (centroids**2).sum(axis=1)[None, :] - 2.0 * data @ centroids.T
    return np.asarray(np.argmin(distances, axis=1), dtype=np.int64)


def cluster_moments(values: FloatArray, labels: IntArray, n_clusters: int) -> tuple[FloatArray, FloatArray]:
    """Per-cluster mean and per-feature variance of ``values`` (original units).

    An empty cluster (possible when k-means merges duplicates) gets the overall mean and variance.
    """
    means = np.empty((n_clusters, values.shape[1]))
    variances = np.empty_like(means)
    for k in range(n_clusters):
        members = values[labels == k]
        if members.shape[0] == 0:
            members = values
        means[k] = members.mean(axis=0)
        variances[k] = members.var(axis=0)
    return means, variances
