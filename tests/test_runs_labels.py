"""Runs carry labels (issue 19 sections 1 and 3): ``--labels`` / ``labels=`` / a zoo entry's
``data.labels`` reach the run's MotionSequences and are recorded with their vocabularies; a
corpus the labels do not fit is refused before the run directory exists; a resume with other
labels is refused naming both; ``motionzoo train classifier_gru`` trains the classifier through
the run machinery (its own fit, val_loss kept, no next-frame callbacks) and ``motionzoo.load``
gives it back."""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

import motionzoo
from motionzoo.cli import main
from motionzoo.data import TakeLabels
from motionzoo.models.classifier import MotionClassifier
from motionzoo.runs import RunError, load_run, read_splits, run_splits, train_run
from motionzoo.runs.plan import describe_run

STYLES = ("active", "angry", "childish")
#: a small classifier: a few seconds on one core
SMALL = ["units=16", "layers=1", "feature_units=8"]


@pytest.fixture(scope="module")
def takes(bvh_dir, tmp_path_factory) -> Path:
    """Six real Bandai-Namco takes, walk and bow in three styles, in a folder of their own."""
    folder = tmp_path_factory.mktemp("takes")
    for content in ("walk", "bow"):
        for style in STYLES:
            name = f"dataset-1_{content}_{style}_001.bvh"
            os.symlink(bvh_dir / "bandai_namco_dataset1" / name, folder / name)
    return folder


@pytest.fixture(scope="module")
def clf_run(takes, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "clf"
    rc = main(["train", "classifier_gru", "--data", str(takes), "--labels", "bandai", "--out", str(out),
               "--epochs", "2", "--verbose", "0", *SMALL])
    assert rc == 0
    return out


def test_cli_trains_the_classifier_through_the_run_machinery(clf_run, takes):
    clf = motionzoo.load(clf_run)
    assert isinstance(clf, MotionClassifier) and clf.fields == ("content", "style")
    preset = TakeLabels.from_preset("bandai")
    assert clf.vocabularies == preset.vocabularies                # the preset's 16 and 15 labels
    assert clf.units == 16 and clf.n_layers == 1 and clf.feature_units == 8
    out = motionzoo.classify(clf, takes / "dataset-1_walk_angry_001.bvh")
    assert out["content"]["label"] in preset.vocabularies["content"]
    assert sum(out["content"]["probabilities"].values()) == pytest.approx(1.0, abs=1e-5)
    # the run records the labels with their vocabularies, in config.yaml and splits.json
    training = yaml.safe_load((clf_run / "config.yaml").read_text())["training"]
    assert training["labels"] == preset.get_config()
    assert read_splits(clf_run)["labels"] == preset.get_config()
    assert "labels: preset 'bandai' (content: 16 labels, style: 15 labels)" in describe_run(clf_run)
    # the classifier's fit: per-field losses, the kept epoch by the mean val accuracy (its
    # val_mean_error: one minus it), no MotionQuality
    metrics = json.loads((clf_run / "metrics.json").read_text())
    assert metrics["monitor"] == "val_mean_error" and metrics["epochs"] == 2
    assert {"val_content_accuracy", "val_style_loss", "val_mean_accuracy"} <= set(metrics)
    assert metrics["val_mean_error"] == pytest.approx(
        1 - (metrics["val_content_accuracy"] + metrics["val_style_accuracy"]) / 2)
    with open(clf_run / "history.csv", newline="") as handle:
        errors = [float(r["val_mean_error"]) for r in csv.DictReader(handle)]
    assert metrics["kept_epoch"] == 1 + int(np.argmin(errors))
    assert not any(k.startswith(("val_ijv", "val_mid", "val_energy")) for k in metrics)
    header = (clf_run / "history.csv").read_text().splitlines()[0].split(",")
    assert "content_loss" in header and "val_ijv" not in header
    # the run's splits are labelled with the recorded ids
    train, val, test = run_splits(load_run(clf_run))
    assert train.label_vocabularies == clf.vocabularies
    ids = train.window_labels["content"]
    assert set(ids.tolist()) <= {preset.encode("content", "walk"), preset.encode("content", "bow")}


def test_resume_with_other_labels_is_refused_naming_both(clf_run):
    before = sorted(p.name for p in clf_run.iterdir())
    with pytest.raises(RunError) as info:
        train_run(None, clf_run, resume=True,
                  labels={"pattern": r"dataset-1_(?P<content>[^_]+)_"}, verbose=0)
    text = str(info.value)
    assert "labels: the run has preset 'bandai' (content: 16 labels, style: 15 labels)" in text
    assert "pattern 'dataset-1_(?P<content>[^_]+)_' (content: 2 labels)" in text   # learnt: bow, walk
    assert sorted(p.name for p in clf_run.iterdir()) == before
    # the same labels are the run's own: nothing left to train (2 of 2 epochs)
    run = train_run(None, clf_run, resume=True, labels="bandai", verbose=0)
    assert run.trained_epochs == 0


def test_labels_that_do_not_fit_the_corpus_are_refused_before_the_run_directory_exists(
        takes, tmp_path, capsys):
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    for f in sorted(takes.iterdir())[:3]:
        os.symlink(f.resolve(), corpus / f.name)
    os.symlink((takes / "dataset-1_walk_active_001.bvh").resolve(), corpus / "walk_07.bvh")
    out = tmp_path / "runs" / "refused"
    rc = main(["train", "classifier_gru", "--data", str(corpus), "--labels", "bandai", "--out", str(out),
               "--epochs", "1", "--verbose", "0", *SMALL])
    err = capsys.readouterr().err
    assert rc != 0
    pattern = TakeLabels.from_preset("bandai").pattern
    assert f"{corpus / 'walk_07.bvh'}: the file name 'walk_07.bvh' does not match the labels " \
           f"pattern {pattern!r} (preset 'bandai')" in err
    assert not out.exists()
    # a table without a row for a file: named, and nothing written either
    table = tmp_path / "labels.csv"
    table.write_text("file,gait\ndataset-1_bow_active_001.bvh,bow\n")
    with pytest.raises(RunError, match=r"dataset-1_bow_angry_001\.bvh: not in the labels table "
                                       + str(table).replace(".", r"\.")):
        train_run("zero_velocity", out, data=str(corpus), labels=str(table), verbose=0)
    assert not out.exists()


def test_a_classifier_without_labels_is_refused_before_anything_is_written(takes, tmp_path):
    from motionzoo.models import model_config

    config = model_config("classifier_gru")
    del config["data"]["labels"]
    out = tmp_path / "nolabels"
    with pytest.raises(RunError, match="classifier_gru is a classifier: it trains on labelled "
                                       "takes; pass --labels"):
        train_run(config, out, data=str(takes), verbose=0)
    assert not out.exists()


def test_a_next_frame_run_carries_table_labels_into_its_splits(takes, tmp_path):
    table = tmp_path / "gait.json"
    table.write_text(json.dumps({p.name: {"gait": p.name.split("_")[1]} for p in takes.iterdir()}))
    out = tmp_path / "zv"
    run = train_run("zero_velocity", out, data=str(takes), labels=str(table), by="file", val=1,
                    test=1, overrides={"window": 30, "step": 10, "fps": 30}, verbose=0)
    recorded = run.training["labels"]
    assert recorded["table"] == str(table) and recorded["vocabularies"] == {"gait": ["bow", "walk"]}
    parts = run_splits(load_run(out))
    for part in parts:
        assert part.label_vocabularies == {"gait": ["bow", "walk"]}
        names = [Path(part.files[i]).name.split("_")[1] for i in np.unique(part._file_idx)]
        assert sorted(set(part.labels.decode("gait", part.window_labels["gait"]))) == sorted(set(names))


def test_an_entrys_data_labels_mapping_reaches_the_run(takes, tmp_path):
    from motionzoo.models import model_config

    config = model_config("zero_velocity")
    config["data"].update(window=30, step=10, fps=30,
                          labels={"pattern": r"dataset-1_(?P<content>[^_]+)_"})   # as YAML writes it
    run = train_run(config, tmp_path / "zv", data=str(takes), verbose=0)
    assert run.training["labels"] == {"preset": None, "pattern": r"dataset-1_(?P<content>[^_]+)_",
                                      "table": None, "vocabularies": {"content": ["bow", "walk"]}}
    train, _, _ = run_splits(load_run(tmp_path / "zv"))
    assert train.label_vocabularies == {"content": ["bow", "walk"]}


def test_cli_evaluate_takes_the_classifier_run_directory(clf_run, takes, tmp_path, capsys):
    zv = tmp_path / "zv"
    train_run("zero_velocity", zv, data=str(takes), overrides={"window": 30, "step": 10, "fps": 30},
              verbose=0)
    out = tmp_path / "eval"
    rc = main(["evaluate", str(zv), "--classifier", str(clf_run), "--data", str(takes),
               "--allow-overlap", "--n-frames", "60", "--n-seeds", "6", "--out", str(out)])
    assert rc == 0
    table = json.loads((out / "table.json").read_text())
    assert table["settings"]["recognition"]["takes"] == 6
    printed = capsys.readouterr().out
    assert "| acc_content |" in printed and "note: diversity: S_d = 6 pairs, not 200" in printed
