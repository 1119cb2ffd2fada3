"""``evaluate(..., classifier=)`` and ``motionzoo evaluate --classifier`` (issue 19 section 3): the
recognition columns per label field for every model and the ground-truth row, the sample counts
used, and an exact cross-check of the ground-truth accuracy against ``classify`` on the same
real continuations."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from motionzoo.cli import main
from motionzoo.data import MotionSequence
from motionzoo.evaluation import evaluate_models
from motionzoo.evaluation.recognition import RecognitionScorer, recognition_columns
from motionzoo.models.classifier import classify, fit_classifier
from motionzoo.runs import train_run

COLUMNS = ["acc_content", "acc_style", "fid", "diversity", "multimodality_content",
           "multimodality_style"]
N_SEEDS, N_FRAMES = 12, 60


@pytest.fixture(scope="module")
def files(walk_bow_files):
    return walk_bow_files


@pytest.fixture(scope="module")
def clf(files):
    train = MotionSequence(files, labels="bandai", seed=0, batch_size=32, window=60, step=10, fps=30,
                           representation="local", verbose=0)
    return fit_classifier(train, epochs=25, seed=0, units=32, layers=1, learning_rate=0.01)


@pytest.fixture(scope="module")
def generator(files, tmp_path_factory):
    """A tiny next-frame run at the classifier's 30 fps (zero_velocity: no weights to train)."""
    out = tmp_path_factory.mktemp("runs") / "zv"
    train_run("zero_velocity", out, data=files, by="file", val=1, test=1,
              overrides={"window": 30, "step": 10, "fps": 30}, verbose=0)
    return out


@pytest.fixture(scope="module")
def test_data(files):
    """The six takes as evaluation seeds, without labels of their own (the classifier's are used)."""
    return MotionSequence(files, window=30, step=10, fps=30, shuffle=False, normalize=False, verbose=0)


@pytest.fixture(scope="module")
def report(generator, test_data, clf):
    import motionzoo

    return evaluate_models({"zv": motionzoo.load(generator)}, test_data, n_frames=N_FRAMES,
                           n_seeds=N_SEEDS, truth_frames=N_FRAMES, classifier=clf)


def test_the_columns_are_there_for_every_row_and_in_range(report):
    assert recognition_columns(["content", "style"]) == COLUMNS
    for name in ("zv", "ground truth"):
        row = report.table[name]
        assert list(row)[-6:] == COLUMNS
        for field in ("content", "style"):
            assert 0.0 <= row[f"acc_{field}"] <= 1.0
            assert np.isfinite(row[f"multimodality_{field}"]) and row[f"multimodality_{field}"] >= 0
        assert np.isfinite(row["fid"]) and row["fid"] >= 0
        # tanh features of 32 units: distances within 2 * sqrt(32)
        assert 0.0 <= row["diversity"] <= 2 * np.sqrt(32)
    rec = report.settings["recognition"]
    assert rec["takes"] == N_SEEDS and rec["diversity_pairs"] == N_SEEDS   # S_d capped by 12 takes
    assert "diversity: S_d = 12 pairs, not 200: there are 12 takes" in rec["notes"]
    assert rec["multimodality_pairs"]["content"] <= 20
    assert "the seed's label is the one asked for" in rec["requested"]
    assert "recognition (" in report.to_markdown() and "note: diversity: S_d = 12" in report.to_markdown()


def test_the_ground_truth_accuracy_is_classify_on_the_same_real_continuations(report, test_data, clf):
    seed, truth = test_data.seeds(N_SEEDS, N_FRAMES)
    asked = test_data.with_labels(clf.labels).seed_labels(N_SEEDS, N_FRAMES)
    assert len(truth) == N_SEEDS and set(asked) == {"content", "style"}
    for field in ("content", "style"):
        wanted = clf.labels.decode(field, asked[field])
        predicted = [classify(clf, take)[field]["label"] for take in truth]
        direct = float(np.mean([p == w for p, w in zip(predicted, wanted)]))
        assert report.table["ground truth"][f"acc_{field}"] == direct
    # the seeds come from both contents: the requested labels are the files'
    assert set(clf.labels.decode("content", asked["content"])) == {"bow", "walk"}


def test_the_scorer_is_deterministic_and_the_real_rows_match_themselves(test_data, clf):
    scorer = RecognitionScorer(clf, test_data, N_SEEDS, N_FRAMES)
    _, truth = test_data.seeds(N_SEEDS, N_FRAMES)
    first, again = scorer.score(truth), scorer.score(truth)
    assert first == again
    nan = scorer.score(np.full_like(truth, np.nan))
    assert all(np.isnan(v) for v in nan.values())


def test_a_model_that_is_no_classifier_is_refused_naming_it(generator, test_data):
    import motionzoo

    with pytest.raises(TypeError, match="expected a MotionClassifier .* found ZeroVelocity|"
                                        "expected a MotionClassifier"):
        RecognitionScorer(motionzoo.load(generator), test_data, N_SEEDS, N_FRAMES)


def test_cli_evaluate_with_a_classifier_file(generator, clf, files, tmp_path, capsys):
    path = tmp_path / "clf.keras"
    clf.save(path)
    out = tmp_path / "eval"
    rc = main(["evaluate", str(generator), "--classifier", str(path), "--data", *files,
               "--allow-overlap", "--n-frames", str(N_FRAMES), "--n-seeds", str(N_SEEDS),
               "--out", str(out)])
    assert rc == 0
    table = json.loads((out / "table.json").read_text())
    assert table["settings"]["recognition"]["fields"] == ["content", "style"]
    assert "acc_content" in capsys.readouterr().out
    assert os.path.isfile(out / "table.csv")
    header = (out / "table.csv").read_text().splitlines()[0].split(",")
    assert header[-6:] == COLUMNS
