"""MotionSequence on position arrays: window counts and contents, order, shuffling, targets, seeds."""
from __future__ import annotations

import warnings

import keras
import numpy as np
import pytest

from motionzoo.data import MotionSequence, from_root_frame, to_window_frame, window_origin
from motionzoo.data.windows import window_index


def _arrays(lengths=(50, 31, 77), J=4, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.standard_normal((n, J, 3)).astype(np.float32) * 10 for n in lengths]


def test_window_index_counts_and_starts():
    f, s = window_index(np.array([10, 3, 7, 5]), window=4, step=2)
    # file 0: starts 0,2,4 (4+4=8 <= 9); file 1 too short; file 2: 0,2; file 3: 0 (0+4 <= 4)
    assert f.tolist() == [0, 0, 0, 2, 2, 3]
    assert s.tolist() == [0, 2, 4, 0, 2, 0]
    # paper setting on one 2752-frame file: starts 0..2500 step 100 with start + 200 <= 2751
    f, s = window_index(np.array([2752]), 200, 100)
    assert len(s) == 26 and s[-1] == 2500


def test_exact_contents_and_targets_in_source_order():
    arrs = _arrays()
    ds = MotionSequence(arrs, window=10, step=5, batch_size=4, shuffle=False, normalize=False)
    flat = [a.reshape(a.shape[0], -1) for a in arrs]
    expected = [(i, s) for i, a in enumerate(flat) for s in range(0, a.shape[0] - 10, 5)]
    assert ds.n_windows == len(expected) == 8 + 5 + 14
    assert len(ds) == int(np.ceil(len(expected) / 4))
    k = 0
    for b in range(len(ds)):
        X, y = ds[b]
        assert X.dtype == np.float32 and y.dtype == np.float32
        for x_i, y_i in zip(X, y):
            f, s = expected[k]
            np.testing.assert_array_equal(x_i, flat[f][s:s + 10])
            np.testing.assert_array_equal(y_i, flat[f][s + 10])
            k += 1
    assert k == len(expected)
    assert ds[-1][0].shape == (len(expected) % 4 or 4, 10, 12)  # the last batch is partial
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_sequence_targets_are_x_shifted_by_one_frame():
    arrs = _arrays()
    ds = MotionSequence(arrs, window=10, step=5, batch_size=8, shuffle=False, normalize=False,
                        targets="sequence")
    X, y = ds[0]
    assert y.shape == X.shape == (8, 10, 12)
    np.testing.assert_array_equal(y[:, :-1], X[:, 1:])
    flat = arrs[0].reshape(50, -1)
    np.testing.assert_array_equal(y[1], flat[6:16])


def test_shuffle_is_deterministic_per_seed_and_reshuffles_each_epoch():
    arrs = _arrays()
    a = MotionSequence(arrs, window=10, step=5, batch_size=64, seed=3, normalize=False)
    b = MotionSequence(arrs, window=10, step=5, batch_size=64, seed=3, normalize=False)
    ref = MotionSequence(arrs, window=10, step=5, batch_size=64, shuffle=False, normalize=False)
    Xa, Xb, Xr = a[0][0], b[0][0], ref[0][0]
    np.testing.assert_array_equal(Xa, Xb)
    assert not np.array_equal(Xa, Xr)
    # same set of windows, different order
    key = lambda X: sorted(map(bytes, X.reshape(len(X), -1)))  # noqa: E731
    assert key(Xa) == key(Xr)
    a.on_epoch_end()
    b.on_epoch_end()
    np.testing.assert_array_equal(a[0][0], b[0][0])
    assert not np.array_equal(a[0][0], Xa)


def test_pydataset_kwargs_pass_through_and_shapes_for_fit():
    ds = MotionSequence(_arrays(), window=10, step=5, batch_size=4, workers=2, use_multiprocessing=False,
                        max_queue_size=3)
    assert isinstance(ds, keras.utils.PyDataset)
    assert (ds.workers, ds.use_multiprocessing, ds.max_queue_size) == (2, False, 3)
    assert ds.n_features == 12 and ds.window == 10 and ds.fps == 120.0
    assert ds.joint_names == ["joint_0", "joint_1", "joint_2", "joint_3"] and ds.parents is None


def test_windows_are_not_materialised():
    arrs = [a.reshape(a.shape[0], -1) for a in _arrays((5000,), J=8)]
    ds = MotionSequence(arrs, window=200, step=10, normalize=False)
    # zero-copy for float32 (F, 3J) input; the index is two ints per window
    assert ds._store.arrays[0] is arrs[0] or np.shares_memory(ds._store.arrays[0], arrs[0])
    assert ds.nbytes < arrs[0].nbytes * 1.05


def test_normalized_batches_use_the_fitted_statistics():
    arrs = _arrays()
    raw = MotionSequence(arrs, window=10, step=5, batch_size=8, shuffle=False, normalize=False)
    ds = MotionSequence(arrs, window=10, step=5, batch_size=8, shuffle=False)
    n = ds.normalizer
    X, y = ds[0]
    Xr, yr = raw[0]
    np.testing.assert_allclose(X, (Xr - n.mean_) / n.scale_, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(y, (yr - n.mean_) / n.scale_, rtol=1e-5, atol=1e-5)
    # fitted on the input frames of the windows, each weighted by how many windows hold it
    frames = np.concatenate([raw[i][0].reshape(-1, 12) for i in range(len(raw))])
    np.testing.assert_allclose(n.mean_, frames.mean(0), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(n.scale_, frames.std(0), rtol=1e-6)


def test_root_window_relative_to_first_frame_ground_projection():
    arrs = _arrays()
    g = MotionSequence(arrs, window=10, step=5, batch_size=8, shuffle=False, normalize=False)
    w = MotionSequence(arrs, window=10, step=5, batch_size=8, shuffle=False, normalize=False, root="window")
    Xg, yg = g[0]
    Xw, yw = w[0]
    origin = Xg[:, 0, :3].copy()
    origin[:, 1] = 0.0  # Y is up: heights stay
    np.testing.assert_allclose(Xw, Xg - np.tile(origin, 4)[:, None, :], atol=1e-5)
    np.testing.assert_allclose(yw, yg - np.tile(origin, 4), atol=1e-5)
    assert np.all(Xw[:, 0, [0, 2]] == 0) and np.array_equal(Xw[:, :, 1::3], Xg[:, :, 1::3])
    # the documented helpers undo it exactly
    rel, o = to_window_frame(Xg)
    np.testing.assert_allclose(rel, Xw, atol=1e-5)
    np.testing.assert_allclose(o, window_origin(Xg))
    np.testing.assert_allclose(from_root_frame(rel, o), Xg, atol=1e-5)
    zup = MotionSequence(arrs, window=10, step=5, batch_size=8, shuffle=False, normalize=False,
                         root="window", up_axis="z")
    assert np.all(zup[0][0][:, 0, :2] == 0) and np.array_equal(zup[0][0][:, :, 2::3], Xg[:, :, 2::3])


def test_seeds_raw_units_spread_and_followed_by_truth():
    arrs = _arrays()
    ds = MotionSequence(arrs, window=10, step=5, seed=0)  # normalised, shuffled: seeds stay raw, ordered
    seed, truth = ds.seeds(3, 30)
    flat = [a.reshape(a.shape[0], -1) for a in arrs]
    # qualifying windows: start + 40 <= F -> file0: 0,5,10; file1: none; file2: 0..35 (8)
    ok = [(0, s) for s in (0, 5, 10)] + [(2, s) for s in range(0, 40, 5)]
    picks = [ok[i] for i in np.round(np.linspace(0, len(ok) - 1, 3)).astype(int)]
    for k, (f, s) in enumerate(picks):
        np.testing.assert_array_equal(seed[k], flat[f][s:s + 10])
        np.testing.assert_array_equal(truth[k], flat[f][s + 10:s + 40])
    with pytest.raises(ValueError, match="followed by 500 frames"):
        ds.seeds(2, 500)
    with pytest.warns(UserWarning, match="only 11 windows"):
        assert ds.seeds(50, 30)[0].shape == (11, 10, 12)


def test_bad_arguments_raise_clear_errors():
    with pytest.raises(ValueError, match="targets"):
        MotionSequence(_arrays(), window=10, targets="all")
    with pytest.raises(ValueError, match="root"):
        MotionSequence(_arrays(), window=10, root="local")
    with pytest.raises(ValueError, match=r"\(F, J, 3\) or \(F, 3J\)"):
        MotionSequence([np.zeros((30, 7))], window=10)
    with pytest.raises(ValueError, match="NaN"):
        MotionSequence([np.full((30, 6), np.nan)], window=10)
    with pytest.warns(UserWarning, match=r"array\[1\] \(8 frames\)"):
        ds = MotionSequence([np.ones((30, 6)), np.ones((8, 6))], window=10, normalize=False)
    assert ds.n_windows == 1 and len(ds.files) == 1
    # one error that names the short file, and no warning repeating it
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"no file has .* all 1 are 8 frames long: array\[0\] \(8 "):
            MotionSequence([np.ones((8, 6))], window=10)


def test_window_root_normalizer_fits_the_relative_frames_and_subset_shares_positions():
    arrs = _arrays()
    raw = MotionSequence(arrs, window=10, step=5, batch_size=6, shuffle=False, normalize=False, root="window")
    ds = MotionSequence(arrs, window=10, step=5, batch_size=6, shuffle=False, root="window")
    frames = np.concatenate([raw[i][0].reshape(-1, 12) for i in range(len(raw))])
    np.testing.assert_allclose(ds.normalizer.mean_, frames.mean(0), rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(ds.normalizer.scale_, frames.std(0), rtol=1e-5)
    f, s = ds.index
    sub = ds.subset(f[3:9], s[3:9])
    assert sub._store is ds._store and sub.normalizer is ds.normalizer and sub.n_windows == 6
    np.testing.assert_array_equal(sub[0][0], np.concatenate([ds[0][0], ds[1][0]])[3:9])
