"""Per-feature standardisation of motion frames: a scikit-learn transformer.

A :class:`Normalizer` is fitted on the training split only, then applied to
training, validation and test data alike, and saved as plain JSON next to a
model so that generation can undo it. It is a real scikit-learn estimator
(``BaseEstimator`` + ``TransformerMixin``): ``get_params``, ``set_params``,
``sklearn.base.clone``, ``check_is_fitted`` and pipelines work.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_array, check_is_fitted

from motionzoo._io import atomic_open

_FORMAT = "motionzoo.Normalizer/1"
_BLOCK = 2048


def _validated(X: Any, *, ensure_all_finite: bool) -> np.ndarray:
    """X as a dense real array (..., n_features) with at least one sample, checked as scikit-learn
    checks its estimators' input (sparse, complex, 1-D, empty and, in fit, NaN/inf are refused)."""
    return check_array(X, accept_sparse=False, dtype=None, ensure_all_finite=ensure_all_finite,
                       allow_nd=True, ensure_2d=True, input_name="X", estimator="Normalizer",
                       copy=False)


class NormalizerNotFittedError(NotFittedError, RuntimeError):
    """A Normalizer used before ``fit``: scikit-learn's ``NotFittedError`` (a ValueError), and a
    RuntimeError as motionzoo raised before."""


class Normalizer(TransformerMixin, BaseEstimator):
    """Standardise frames per feature: ``(x - mean_) / scale_``.

    A scikit-learn transformer: parameters are set in ``__init__`` only
    (``get_params`` / ``set_params`` / ``clone``); fitted state ends in an
    underscore (``mean_``, ``scale_``, ``var_``, ``n_samples_seen_``,
    ``n_features_in_``), as in scikit-learn's ``StandardScaler``. Features whose variance is (near) zero,
    such as finger joints that never move, get ``scale_ = 1`` so that no NaN or
    infinity can appear in either direction.

    Args:
        with_mean: subtract the per-feature mean.
        with_std: divide by the per-feature standard deviation.
        per_feature: one statistic per feature (3J of them, the default) or a
            single mean and std shared by all features.
        eps: a standard deviation at or below ``eps`` times the largest
            absolute mean (or below ``eps`` when everything is zero) counts as
            zero variance.

    Example:
        >>> import numpy as np
        >>> x = np.array([[0.0, 5.0], [2.0, 5.0]])
        >>> n = Normalizer().fit(x)
        >>> n.transform(x).tolist()
        [[-1.0, 0.0], [1.0, 0.0]]
        >>> np.allclose(n.inverse_transform(n.transform(x)), x)
        True
        >>> from sklearn.pipeline import make_pipeline
        >>> make_pipeline(Normalizer(with_std=False)).fit_transform(x).tolist()
        [[-1.0, 0.0], [1.0, 0.0]]
    """

    def __init__(self, with_mean: bool = True, with_std: bool = True,
                 per_feature: bool = True, eps: float = 1e-6) -> None:
        self.with_mean = with_mean
        self.with_std = with_std
        self.per_feature = per_feature
        self.eps = eps

    # ----------------------------------------------------------------- fitting
    def fit(self, X: np.ndarray, y: Any = None,
            sample_weight: np.ndarray | None = None) -> "Normalizer":
        """Fit mean and scale on ``X`` of shape (..., n_features).

        Args:
            X: frames; every axis but the last is a sample axis.
            y: ignored (scikit-learn's signature, so pipelines can pass it).
            sample_weight: optional non-negative weight per sample (the shape
                of ``X`` without its last axis).

        Returns:
            self.
        """
        self._reset()
        return self.partial_fit(X, sample_weight=sample_weight)

    def partial_fit(self, X: np.ndarray, y: Any = None,
                    sample_weight: np.ndarray | None = None) -> "Normalizer":
        """Update the statistics with another chunk of frames (streaming fit).

        Chunks are merged exactly (Chan et al.'s pairwise update in float64),
        so fitting in chunks equals fitting on their concatenation.
        """
        X = _validated(X, ensure_all_finite=True)
        if self._fitted_any() and X.shape[-1] != self._mean64.shape[0]:
            raise ValueError(f"X has {X.shape[-1]} features, but Normalizer is expecting "
                             f"{self._mean64.shape[0]} features as input (shape {X.shape})")
        X2 = X.reshape(-1, X.shape[-1])
        if sample_weight is None:
            w = None
        else:
            w = np.asarray(sample_weight, dtype=np.float64).reshape(-1)
            if w.shape[0] != X2.shape[0]:
                raise ValueError(f"sample_weight has {w.shape[0]} entries; X has {X2.shape[0]} samples")
            if not np.isfinite(w).all() or (w < 0).any():
                raise ValueError("sample_weight must be finite and >= 0")
            if not self._fitted_any() and not (w > 0).any():
                raise ValueError("sample_weight is zero for every sample: nothing to fit on")
        # blocks small enough for the float64 temporaries to stay in cache
        for b in range(0, X2.shape[0], _BLOCK):
            self._update(X2[b:b + _BLOCK], None if w is None else w[b:b + _BLOCK])
        if self._fitted_any():
            self._finalise(X.shape[-1])
        return self

    def _update(self, Xb: np.ndarray, w: np.ndarray | None) -> None:
        n = float(Xb.shape[0]) if w is None else float(w.sum())
        if n <= 0:
            return
        Xd = Xb.astype(np.float64)  # accumulate in float64: frames can be far from 0
        if w is None:
            mean = Xd.mean(axis=0)
            Xd -= mean
            m2 = np.einsum("ij,ij->j", Xd, Xd)
        else:
            mean = (w @ Xd) / n
            Xd -= mean
            Xd *= Xd
            m2 = w @ Xd
        if not self._fitted_any():
            self.n_samples_seen_, self._mean64, self._m2 = n, mean, m2
            return
        # Chan et al.'s pairwise merge of (n, mean, M2)
        n0, mean0, m20 = self.n_samples_seen_, self._mean64, self._m2
        tot = n0 + n
        delta = mean - mean0
        self._mean64 = mean0 + delta * (n / tot)
        self._m2 = m20 + m2 + delta ** 2 * (n0 * n / tot)
        self.n_samples_seen_ = tot

    def _reset(self) -> None:
        for name in ("n_samples_seen_", "_mean64", "_m2", "mean_", "var_", "scale_", "n_features_in_"):
            if hasattr(self, name):
                delattr(self, name)

    def _fitted_any(self) -> bool:
        return hasattr(self, "_mean64")

    def _finalise(self, n_features: int) -> None:
        mean = self._mean64
        var = self._m2 / self.n_samples_seen_
        if not self.per_feature:
            # pooled over features: law of total variance
            gmean = mean.mean()
            var = np.full_like(var, (var + (mean - gmean) ** 2).mean())
            mean = np.full_like(mean, gmean)
        var = np.maximum(var, 0.0)
        std = np.sqrt(var)
        # zero variance relative to the data's magnitude -> scale 1 (never divide by ~0)
        tol = self.eps * max(1.0, float(np.abs(mean).max(initial=0.0)))
        scale = np.where(std <= tol, 1.0, std)
        self.n_features_in_ = n_features
        self.mean_ = mean if self.with_mean else np.zeros_like(mean)
        self.var_ = var
        self.scale_ = scale if self.with_std else np.ones_like(scale)

    # --------------------------------------------------------------- applying
    @property
    def fitted(self) -> bool:
        """Whether ``fit`` (or ``from_dict``) has set the statistics."""
        return hasattr(self, "mean_")

    def __sklearn_is_fitted__(self) -> bool:
        return self.fitted

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True  # windows (N, T, 3J) are normalised per feature too
        return tags

    def _check(self, X: Any, ensure_all_finite: bool = False) -> np.ndarray:
        try:
            check_is_fitted(self)
        except NotFittedError:
            raise NormalizerNotFittedError("this Normalizer is not fitted yet: call fit(X) on the "
                                           "training data first") from None
        # data going in must be finite; a model's output coming back may not be, and
        # generation reports that itself (GenerationDiverged)
        X = _validated(X, ensure_all_finite=ensure_all_finite)
        if X.shape[-1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[-1]} features, but Normalizer is expecting "
                             f"{self.n_features_in_} features as input (shape {X.shape})")
        return X

    def _dtype(self, X: np.ndarray) -> np.dtype:
        return X.dtype if np.issubdtype(X.dtype, np.floating) else np.dtype(np.float64)

    def transform(self, X: np.ndarray, copy: bool = True) -> np.ndarray:
        """Return ``(X - mean_) / scale_`` in X's float dtype (float64 for integers).

        Args:
            X: array (..., n_features).
            copy: when False and X is a writable float array, normalise it in place.
        """
        X = self._check(X, ensure_all_finite=True)
        dt = self._dtype(X)
        out = X.astype(dt, copy=copy) if (copy or X.dtype != dt) else X
        out -= self.mean_.astype(dt)
        out *= (1.0 / self.scale_).astype(dt)
        return out

    def inverse_transform(self, X: np.ndarray, copy: bool = True) -> np.ndarray:
        """Undo :meth:`transform`: ``X * scale_ + mean_``."""
        X = self._check(X)
        dt = self._dtype(X)
        out = X.astype(dt, copy=copy) if (copy or X.dtype != dt) else X
        out *= self.scale_.astype(dt)
        out += self.mean_.astype(dt)
        return out

    def fit_transform(self, X: np.ndarray, y: Any = None, **fit_params: Any) -> np.ndarray:
        """``fit(X, **fit_params)`` then ``transform(X)``."""
        return self.fit(X, y, **fit_params).transform(X)

    # ------------------------------------------------------------ persistence
    def get_config(self) -> dict[str, Any]:
        """The constructor parameters as plain data (``get_params()``, what ``to_dict`` saves)."""
        return dict(self.get_params(deep=False))

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> "Normalizer":
        """An unfitted Normalizer with these parameters."""
        return cls(**config)

    def to_dict(self) -> dict[str, Any]:
        """Parameters and fitted state as plain JSON-able data (lists of floats)."""
        d: dict[str, Any] = {"format": _FORMAT, "config": self.get_config()}
        if self.fitted:
            d.update(mean=self.mean_.tolist(), scale=self.scale_.tolist(), var=self.var_.tolist(),
                     n_samples_seen=float(self.n_samples_seen_))
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Normalizer":
        """Rebuild a Normalizer from :meth:`to_dict` output."""
        if d.get("format") != _FORMAT:
            raise ValueError(f"not a motionzoo Normalizer state: format is {d.get('format')!r}, "
                             f"expected {_FORMAT!r}")
        obj = cls.from_config(d.get("config", {}))
        if "mean" in d:
            mean = np.asarray(d["mean"], dtype=np.float64)
            scale = np.asarray(d["scale"], dtype=np.float64)
            if mean.shape != scale.shape or mean.ndim != 1:
                raise ValueError(f"Normalizer state: mean {mean.shape} and scale {scale.shape} "
                                 "must be equal-length lists")
            if not (np.isfinite(mean).all() and np.isfinite(scale).all() and (scale > 0).all()):
                raise ValueError("Normalizer state: mean must be finite and scale finite and > 0")
            obj.mean_, obj.scale_ = mean, scale
            obj.var_ = np.asarray(d.get("var", scale ** 2), dtype=np.float64)
            obj.n_samples_seen_ = float(d.get("n_samples_seen", 0.0))
            obj.n_features_in_ = int(mean.shape[0])
            obj._mean64 = mean.copy()
            obj._m2 = obj.var_ * obj.n_samples_seen_
        return obj

    def save(self, path: str | os.PathLike) -> Path:
        """Write :meth:`to_dict` as JSON (atomically: temp file, then rename)."""
        path = Path(path)
        with atomic_open(path, "w") as handle:
            handle.write(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Normalizer":
        """Read a Normalizer saved by :meth:`save`."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not valid Normalizer JSON ({e})") from None
        return cls.from_dict(d)

    def __repr__(self) -> str:
        state = f"fitted on {self.n_samples_seen_:g} frames" if self.fitted else "not fitted"
        return f"Normalizer(n_features={getattr(self, 'n_features_in_', None)}, {state})"
