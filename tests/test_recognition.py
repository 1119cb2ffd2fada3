"""Recognition metrics (Action2Motion / ACTOR protocol): accuracy, FID, diversity, multimodality."""
import numpy as np
import pytest
import scipy.linalg

from motionzoo import metrics
from motionzoo.recognition import diversity, frechet_distance, multimodality, recognition_accuracy


def _fid_reference(a, b):
    """The FID reference code's formula (pytorch-fid): scipy's sqrtm of the covariance product."""
    mu = a.mean(0) - b.mean(0)
    sa, sb = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    cross = scipy.linalg.sqrtm(sa @ sb).real
    return mu @ mu + np.trace(sa + sb - 2 * cross)


def test_fid_matches_the_reference_formula_on_correlated_features():
    rng = np.random.default_rng(0)
    mix = rng.normal(size=(6, 6))
    a = rng.normal(size=(400, 6)) @ mix
    b = rng.normal(size=(300, 6)) @ (mix * 1.3) + 0.5
    assert frechet_distance(a, b) == pytest.approx(_fid_reference(a, b), rel=1e-8)


def test_fid_is_zero_for_the_same_set_and_the_closed_form_in_one_dimension():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(50, 4))
    assert frechet_distance(a, a) == pytest.approx(0.0, abs=1e-9)
    x, y = rng.normal(size=(80, 1)), 3.0 * rng.normal(size=(90, 1)) + 2.0
    want = (x.mean() - y.mean()) ** 2 + (x.std(ddof=1) - y.std(ddof=1)) ** 2
    assert frechet_distance(x, y) == pytest.approx(want, rel=1e-10)


def test_fid_does_not_change_when_both_sets_are_rotated():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(100, 3)), rng.normal(size=(120, 3)) * [1, 2, 3]
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    assert frechet_distance(a @ q, b @ q) == pytest.approx(frechet_distance(a, b), rel=1e-9)


def test_diversity_is_the_mean_distance_of_random_pairs():
    rng = np.random.default_rng(3)
    v = rng.uniform(size=(40, 1))
    # with replacement (more pairs than takes) the expectation is the mean over all ordered pairs
    want = np.abs(v - v.T).mean()
    assert diversity(v, n_pairs=200_000, random_state=0) == pytest.approx(want, rel=0.01)
    assert diversity(np.ones((10, 3)), n_pairs=5, random_state=0) == 0.0
    assert diversity(v, random_state=7) == diversity(v, random_state=7)      # reproducible
    assert diversity(v, random_state=7) != diversity(v, random_state=8)


def test_multimodality_averages_the_within_label_distances_over_labels():
    # label a: two points 1 apart, label b: two points 3 apart; a random pair (with replacement)
    # is two different points half the time: expectation (0.5 * 1 + 0.5 * 3) / 2 = 1
    v = np.array([[0.0], [1.0], [10.0], [13.0]])
    lab = np.array(["a", "a", "b", "b"])
    assert multimodality(v, lab, n_pairs=100_000, random_state=0) == pytest.approx(1.0, rel=0.01)
    # identical takes within each label: 0, however far the labels are apart
    same = np.array([[0.0], [0.0], [50.0], [50.0]])
    assert multimodality(same, lab, n_pairs=10, random_state=0) == 0.0
    assert diversity(same, n_pairs=1000, random_state=0) > 20


def test_accuracy_from_labels_or_from_scores():
    assert recognition_accuracy(["walk", "run", "walk", "bow"], ["walk", "walk", "walk", "bow"]) == 0.75
    scores = np.array([[0.9, 0.1], [0.2, 0.8], [0.6, 0.4]])
    assert recognition_accuracy(scores, [0, 1, 1]) == pytest.approx(2 / 3)


@pytest.mark.parametrize("call, message", [
    (lambda: frechet_distance(np.zeros((5, 2)), np.zeros((5, 3))), "2 dims, generated 3"),
    (lambda: frechet_distance(np.zeros((1, 2)), np.zeros((5, 2))), "at least 2 takes per set"),
    (lambda: frechet_distance(np.full((3, 2), np.nan), np.zeros((5, 2))), "non-finite"),
    (lambda: diversity(np.zeros((5, 2)), n_pairs=0), "number of pairs >= 1"),
    (lambda: diversity(np.zeros(5)), "shape (takes, dims)"),
    (lambda: multimodality(np.zeros((3, 2)), ["a", "a", "b"]), "label(s) b have fewer than 2"),
    (lambda: multimodality(np.zeros((3, 2)), ["a", "a"]), "one label per take (3)"),
    (lambda: recognition_accuracy([1, 2], [1]), "one prediction per requested label"),
])
def test_bad_input_is_refused_naming_what_was_found(call, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call()


def test_the_metrics_module_exports_them():
    assert metrics.frechet_distance is frechet_distance and "multimodality" in metrics.__all__
