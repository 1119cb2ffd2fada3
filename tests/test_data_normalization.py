"""Normalizer: round trip, zero variance, streaming fit, JSON state."""
from __future__ import annotations

import json

import numpy as np
import pytest

from motionzoo.data import Normalizer


def test_round_trip_and_standardised_statistics():
    rng = np.random.default_rng(0)
    X = rng.normal([100.0, -5.0, 3.0], [20.0, 0.5, 7.0], size=(4000, 3))
    n = Normalizer().fit(X)
    Z = n.transform(X)
    np.testing.assert_allclose(Z.mean(0), 0.0, atol=1e-12)
    np.testing.assert_allclose(Z.std(0), 1.0, rtol=1e-12)
    np.testing.assert_allclose(n.inverse_transform(Z), X, rtol=1e-12, atol=1e-10)
    # float32 batches stay float32 and round-trip to float32 precision
    X32 = X.astype(np.float32).reshape(40, 100, 3)
    Z32 = n.transform(X32)
    assert Z32.dtype == np.float32 and Z32.shape == (40, 100, 3)
    np.testing.assert_allclose(n.inverse_transform(Z32), X32, rtol=1e-5, atol=1e-4)


def test_zero_variance_features_give_no_nan_or_inf():
    X = np.column_stack([np.linspace(0, 1, 50), np.full(50, 12.5), np.full(50, 0.0)])
    n = Normalizer().fit(X)
    assert n.scale_.tolist()[1:] == [1.0, 1.0]
    Z = n.transform(X)
    assert np.isfinite(Z).all()
    np.testing.assert_array_equal(Z[:, 1:], 0.0)
    np.testing.assert_allclose(n.inverse_transform(Z), X, atol=1e-12)
    # constant up to float32 rounding still counts as constant, not as a tiny scale
    Xn = np.column_stack([np.linspace(0, 1, 50), 150.0 + 1e-6 * np.sin(np.arange(50))])
    assert Normalizer().fit(Xn).scale_[1] == 1.0


def test_partial_fit_equals_fit_and_weights_equal_repeats():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(999, 5)) * 3 + 40
    full = Normalizer().fit(X)
    stream = Normalizer()
    for c in np.array_split(X, 7):
        stream.partial_fit(c)
    np.testing.assert_allclose(stream.mean_, full.mean_, rtol=1e-12)
    np.testing.assert_allclose(stream.scale_, full.scale_, rtol=1e-10)
    w = rng.integers(0, 4, size=999)
    weighted = Normalizer().fit(X, sample_weight=w)
    repeated = Normalizer().fit(np.repeat(X, w, axis=0))
    np.testing.assert_allclose(weighted.mean_, repeated.mean_, rtol=1e-12)
    np.testing.assert_allclose(weighted.scale_, repeated.scale_, rtol=1e-10)


def test_json_state_save_load(tmp_path):
    X = np.random.default_rng(2).normal(size=(100, 6)) * [1, 2, 3, 4, 5, 0]
    n = Normalizer().fit(X)
    d = n.to_dict()
    json.dumps(d)  # plain data
    path = n.save(tmp_path / "normalizer.json")
    m = Normalizer.load(path)
    np.testing.assert_array_equal(m.mean_, n.mean_)
    np.testing.assert_array_equal(m.scale_, n.scale_)
    np.testing.assert_array_equal(m.transform(X), n.transform(X))
    assert Normalizer.from_dict(d).get_config() == n.get_config()
    assert not Normalizer.from_dict(Normalizer().to_dict()).fitted
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        Normalizer.load(tmp_path / "bad.json")
    with pytest.raises(ValueError, match="format"):
        Normalizer.from_dict({"mean": [0.0]})


def test_options_and_errors():
    X = np.array([[0.0, 10.0], [2.0, 30.0]])
    assert Normalizer(with_std=False).fit(X).transform(X).tolist() == [[-1.0, -10.0], [1.0, 10.0]]
    assert Normalizer(with_mean=False).fit(X).transform(X).tolist() == [[0.0, 1.0], [2.0, 3.0]]
    g = Normalizer(per_feature=False).fit(X)
    assert g.mean_.tolist() == [10.5, 10.5]
    np.testing.assert_allclose(g.scale_, np.std(X))
    with pytest.raises(RuntimeError, match="not fitted"):
        Normalizer().transform(X)
    with pytest.raises(ValueError, match="X has 5 features, but Normalizer is expecting 2"):
        Normalizer().fit(X).transform(np.zeros((3, 5)))


# ------------------------------------------------------------------ a scikit-learn estimator
def test_get_params_set_params_and_clone():
    from sklearn.base import clone

    n = Normalizer(with_std=False, eps=1e-3)
    assert n.get_params() == {"with_mean": True, "with_std": False, "per_feature": True, "eps": 1e-3}
    assert n.set_params(per_feature=False) is n and n.per_feature is False
    fitted = n.fit(np.arange(12.0).reshape(4, 3))
    copy = clone(fitted)
    assert copy.get_params() == fitted.get_params() and not copy.fitted and fitted.fitted
    assert Normalizer.from_dict(fitted.to_dict()).get_params() == fitted.get_params()
    with pytest.raises(ValueError, match="Invalid parameter 'scale'"):
        n.set_params(scale=2.0)


def test_pipeline_and_standard_scaler_agree():
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    X = np.random.default_rng(0).normal(3.0, 2.0, size=(50, 6))
    y = np.zeros(50)
    ours = make_pipeline(Normalizer()).fit(X, y)       # y is passed on and ignored
    np.testing.assert_allclose(ours.transform(X), StandardScaler().fit_transform(X), atol=1e-12)
    w = np.random.default_rng(1).uniform(0.5, 2.0, size=50)
    pipe = make_pipeline(Normalizer()).fit(X, normalizer__sample_weight=w)
    np.testing.assert_allclose(pipe[-1].mean_, np.average(X, axis=0, weights=w), atol=1e-12)
    np.testing.assert_allclose(Normalizer().fit(X, y).mean_, X.mean(axis=0), atol=1e-12)


def test_check_is_fitted_and_the_not_fitted_error():
    from sklearn.exceptions import NotFittedError
    from sklearn.utils.validation import check_is_fitted

    n = Normalizer()
    with pytest.raises(NotFittedError):
        check_is_fitted(n)
    for error in (NotFittedError, RuntimeError, ValueError):   # RuntimeError: as before
        with pytest.raises(error, match="not fitted yet"):
            n.transform(np.zeros((2, 3)))
    check_is_fitted(n.fit(np.ones((2, 3))))
    check_is_fitted(Normalizer.from_dict(n.to_dict()))


def test_passes_scikit_learns_check_estimator():
    """Issue 21 #25: all of sklearn's estimator checks pass (NaN/inf, empty, 1-D, complex,
    sparse, feature count, all-zero weights); only checks needing absent libraries may skip."""
    from sklearn.utils.estimator_checks import check_estimator

    results = check_estimator(Normalizer(), on_fail=None)
    failed = [(r["check_name"], str(r["exception"])[:200]) for r in results if r["status"] == "failed"]
    assert failed == []
    assert sum(r["status"] == "passed" for r in results) >= 50


@pytest.mark.parametrize("bad, match", [
    (np.array([[1.0, np.nan]]), "NaN"),
    (np.array([[1.0, np.inf]]), "infinity"),
    (np.zeros((0, 3)), "0 sample"),
    (np.array([1.0, 2.0]), "Expected 2D array"),
    (np.array([[1 + 2j, 0j]]), "Complex data not supported"),
])
def test_fit_refuses_bad_input_with_a_clear_message(bad, match):
    with pytest.raises(ValueError, match=match):
        Normalizer().fit(bad)


def test_transform_checks_the_feature_count_and_3d_windows_still_work():
    x = np.arange(24, dtype=np.float32).reshape(2, 3, 4)        # (N, T, F) windows
    n = Normalizer().fit(x)
    out = n.transform(x)
    assert out.dtype == np.float32 and out.shape == (2, 3, 4)
    np.testing.assert_allclose(n.inverse_transform(out), x, atol=1e-5)
    with pytest.raises(ValueError, match="X has 3 features, but Normalizer is expecting 4"):
        n.transform(x[..., :3])
    with pytest.raises(ValueError, match="X has 3 features, but Normalizer is expecting 4"):
        n.partial_fit(x[..., :3])
    with pytest.raises(ValueError, match="zero for every sample"):
        Normalizer().fit(x[0], sample_weight=np.zeros(3))
    # a diverged model's output may come back as NaN: inverse_transform passes it on
    assert np.isnan(n.inverse_transform(np.full((1, 4), np.nan))).all()
