"""Recognition metrics of generated motion: accuracy, FID, diversity and multimodality.

The protocol of action-conditioned motion generation (Action2Motion, Guo et al. 2020, section
5.1; ACTOR, Petrovich et al. 2021, section 4.1): a classifier trained on real motion gives every
take a feature vector (its penultimate layer) and a predicted label, and four figures compare
generated takes with real ones. For features ``v`` (one row per take):

- **Recognition accuracy**: the share of generated takes the classifier assigns the label they
  were generated for.
- **FID** (Frechet Inception Distance, Heusel et al. 2017, in the classifier's feature space):
  with means ``mu`` and covariances ``S`` of the real (r) and generated (g) features,

      FID = ||mu_r - mu_g||^2 + tr(S_r + S_g - 2 (S_r S_g)^(1/2))

- **Diversity**: two subsets of ``S_d`` takes drawn at random from all takes (Action2Motion:
  ``S_d = 200``), paired in order,

      Diversity = 1/S_d * sum_i ||v_i - v'_i||

- **Multimodality**: the same within each label ``c`` of ``C``, with ``S_l`` pairs per label
  (Action2Motion: ``S_l = 20``),

      Multimodality = 1/(C * S_l) * sum_c sum_i ||v_c,i - v'_c,i||

Diversity and multimodality of real takes are the ground-truth row to compare with. All are
plain numpy; draws follow scikit-learn's ``random_state``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from sklearn.utils import check_random_state

__all__ = ["recognition_accuracy", "frechet_distance", "diversity", "multimodality"]


def _features(features: ArrayLike, name: str) -> np.ndarray:
    v = np.asarray(features, dtype=np.float64)
    if v.ndim != 2 or v.shape[0] == 0:
        raise ValueError(f"{name}: expected features of shape (takes, dims) with at least one take, "
                         f"found shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name}: the features hold {int((~np.isfinite(v)).sum())} non-finite value(s)")
    return v


def recognition_accuracy(predicted: ArrayLike, requested: ArrayLike) -> float:
    """Share of takes whose predicted label is the requested one.

    Args:
        predicted: (N,) labels the classifier predicts, or (N, C) probabilities / scores
            (the arg-max is the prediction).
        requested: (N,) labels the takes were generated for (same kind as the predictions:
            class indices for scores).

    Example:
        >>> recognition_accuracy(["walk", "run", "walk"], ["walk", "walk", "walk"])
        0.6666666666666666
    """
    p = np.asarray(predicted)
    if p.ndim == 2:
        p = p.argmax(axis=1)
    r = np.asarray(requested)
    if p.ndim != 1 or p.shape != r.shape or p.size == 0:
        raise ValueError(f"recognition_accuracy: expected one prediction per requested label, found "
                         f"predictions of shape {np.shape(predicted)} and labels of shape {r.shape}")
    return float(np.mean(p == r))


def _sqrt_psd(a: np.ndarray) -> np.ndarray:
    w, q = np.linalg.eigh((a + a.T) / 2)
    return (q * np.sqrt(np.clip(w, 0.0, None))) @ q.T


def frechet_distance(real: ArrayLike, generated: ArrayLike) -> float:
    """FID between two sets of features: the Frechet distance of Gaussians fitted to each.

    ``tr((S_r S_g)^(1/2))`` is computed as the trace of the square root of the symmetric
    ``S_r^(1/2) S_g S_r^(1/2)`` (same eigenvalues), so no complex parts arise from rounding.
    Covariances are the unbiased sample ones (``np.cov``), as in the FID reference code.

    Args:
        real, generated: (N, D) and (M, D) features, N and M >= 2.

    Returns:
        The distance (>= 0; 0 for identical sets up to rounding).

    Example:
        >>> a = np.array([[0.0], [2.0]]); b = a + 3.0             # same spread, means 3 apart
        >>> round(frechet_distance(a, b), 6)
        9.0
    """
    r, g = _features(real, "frechet_distance: real"), _features(generated, "frechet_distance: generated")
    if r.shape[1] != g.shape[1]:
        raise ValueError(f"frechet_distance: real features have {r.shape[1]} dims, generated {g.shape[1]}")
    if min(len(r), len(g)) < 2:
        raise ValueError(f"frechet_distance: a covariance needs at least 2 takes per set; found "
                         f"{len(r)} real and {len(g)} generated")
    mu = r.mean(0) - g.mean(0)
    sr = np.atleast_2d(np.cov(r, rowvar=False))
    sg = np.atleast_2d(np.cov(g, rowvar=False))
    root = _sqrt_psd(sr)
    cross = np.sqrt(np.clip(np.linalg.eigvalsh(root @ sg @ root), 0.0, None)).sum()
    return float(max(mu @ mu + np.trace(sr) + np.trace(sg) - 2.0 * cross, 0.0))


def _pairs(n: int, size: int, rng: np.random.RandomState, where: str) -> tuple[np.ndarray, np.ndarray]:
    if size < 1:
        raise ValueError(f"{where}: expected a number of pairs >= 1, found {size}")
    if n < 2:
        raise ValueError(f"{where}: needs at least 2 takes, found {n}")
    replace = size > n
    return rng.choice(n, size, replace=replace), rng.choice(n, size, replace=replace)


def diversity(features: ArrayLike, n_pairs: int = 200, random_state: Any = None) -> float:
    """Mean distance between randomly paired takes (Action2Motion's diversity, ``S_d = 200``).

    Two index sets of ``n_pairs`` are drawn independently (without replacement when there are
    at least ``n_pairs`` takes, with replacement otherwise), and the i-th of one is paired with
    the i-th of the other.

    Args:
        features: (N, D) features of all takes (every label).
        n_pairs: ``S_d``.
        random_state: None, an int or a ``numpy.random.RandomState`` (scikit-learn's convention).

    Example:
        >>> v = np.array([[0.0, 0.0], [3.0, 4.0]])
        >>> 0.0 <= diversity(v, n_pairs=10, random_state=0) <= 5.0
        True
    """
    v = _features(features, "diversity")
    i, j = _pairs(len(v), int(n_pairs), check_random_state(random_state), "diversity")
    return float(np.linalg.norm(v[i] - v[j], axis=1).mean())


def multimodality(features: ArrayLike, labels: ArrayLike, n_pairs: int = 20,
                  random_state: Any = None) -> float:
    """Mean distance between randomly paired takes of the same label, averaged over labels
    (Action2Motion's multimodality, ``S_l = 20``).

    Args:
        features: (N, D) features of all takes.
        labels: (N,) the label of each take (the requested one for generated takes).
        n_pairs: ``S_l``, pairs drawn per label as in :func:`diversity`.
        random_state: None, an int or a ``numpy.random.RandomState``.

    Raises:
        ValueError: a label has fewer than 2 takes (it has no pair), naming it.

    Example:
        >>> v = np.array([[0.0], [1.0], [5.0], [5.0]])
        >>> multimodality(v, ["a", "a", "b", "b"], n_pairs=1, random_state=0) <= 0.5
        True
    """
    v = _features(features, "multimodality")
    lab = np.asarray(labels)
    if lab.shape != (len(v),):
        raise ValueError(f"multimodality: expected one label per take ({len(v)}), found labels of "
                         f"shape {lab.shape}")
    rng = check_random_state(random_state)
    values, counts = np.unique(lab, return_counts=True)
    few = values[counts < 2]
    if few.size:
        raise ValueError(f"multimodality: label(s) {', '.join(map(str, few[:5]))} have fewer than 2 "
                         f"takes; each label needs at least 2")
    total = 0.0
    for value in values:
        idx = np.flatnonzero(lab == value)
        i, j = _pairs(idx.size, int(n_pairs), rng, f"multimodality (label {value})")
        total += np.linalg.norm(v[idx[i]] - v[idx[j]], axis=1).mean()
    return float(total / values.size)
