"""The shipped classifier preset (issue 19 sections 3 and 5): classifier_gru trained on Bandai-Namco
dataset 1, its card (held-out accuracy per field, split, licence), its sha256-checked float16
weights, and its predictions on the held-out takes reproducing the card."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import motionzoo
from motionzoo.data import TakeLabels
from motionzoo.models.classifier import MotionClassifier
from motionzoo.presets import PresetError, load_preset, preset_card, preset_dir

NAME = "classifier_gru"


@pytest.fixture(scope="module")
def card():
    return preset_card(NAME)


@pytest.fixture(scope="module")
def clf():
    return motionzoo.load(NAME)


def test_the_card_records_held_out_accuracy_split_and_licence(card):
    assert card["kind"] == "classifier" and card["name"] == NAME and NAME in motionzoo.list_presets()
    assert card["weights"]["dtype"] == "float16" and card["licence"]["name"] == "CC BY-NC 4.0"
    assert "Bandai Namco Research Inc." in card["licence"]["attribution"]
    training = card["training"]
    assert "file_split(seed=0, test_share=0.15)" in training["split"] and training["command"]
    held, trained = training["held_out"], training["train_files"]
    assert (len(held), len(trained)) == (26, 148) and not set(held) & set(trained)
    acc = card["accuracy"]
    assert set(acc["fields"]) == {"content", "style"}
    assert sorted([*acc["predictions"], *acc["skipped"]]) == sorted(held)
    labels = TakeLabels.from_config(card["labels"])
    for field, row in acc["fields"].items():
        # the accuracy is the recorded predictions against the file names' labels
        right = [p[field] == labels.labels_for(n)[field] for n, p in acc["predictions"].items()]
        assert row["take_accuracy"] == pytest.approx(np.mean(right), abs=1e-6)
        assert row["take_accuracy"] > 2 * max(row["chance_uniform"], row["chance_majority"])
        assert row["float32_take_accuracy"] == pytest.approx(row["take_accuracy"], abs=1 / 25 + 1e-9)
    assert (preset_dir(NAME) / "PRESET.md").read_text().count("| content |") == 1


def test_load_gives_a_classifier_with_its_labels_and_conventions(clf, card):
    assert isinstance(clf, MotionClassifier) and clf.preset_card["name"] == NAME
    assert clf.fields == ("content", "style") and clf.vocabularies == card["labels"]["vocabularies"]
    conv = clf.conventions
    assert (conv.representation_name, conv.fps, conv.window) == ("local", 30.0, 60)
    assert conv.skeleton.n_joints == 22
    assert clf.labels.mirror_ids("content")[clf.labels.encode("content", "walk-left")] == \
        clf.labels.encode("content", "walk-right")


def test_held_out_takes_reproduce_the_cards_predictions_and_accuracy(clf, card, bvh_dir):
    folder = bvh_dir / "bandai_namco_dataset1"
    acc, spec = card["accuracy"], card["regression"]
    got = {n: motionzoo.classify(clf, folder / n) for n in acc["predictions"]}
    assert {n: {f: o[f]["label"] for f in o} for n, o in got.items()} == acc["predictions"]
    for name in spec["files"]:
        for field, probs in spec["probabilities"][name].items():
            assert list(got[name][field]["probabilities"]) == list(probs)
            np.testing.assert_allclose(list(got[name][field]["probabilities"].values()),
                                       list(probs.values()), atol=spec["atol"])
    # the public call takes the preset's name too
    first = spec["files"][0]
    assert motionzoo.classify(NAME, folder / first) == got[first]


def test_a_corrupt_classifier_preset_is_refused_naming_both_hashes(tmp_path):
    copy = tmp_path / NAME
    shutil.copytree(preset_dir(NAME), copy)
    data = bytearray((copy / "weights.npz").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (copy / "weights.npz").write_bytes(bytes(data))
    expected = json.loads((copy / "card.json").read_text())["weights"]["sha256"]
    with pytest.raises(PresetError) as info:
        load_preset(copy)
    found = motionzoo.presets.sha256_file(copy / "weights.npz")
    assert expected in str(info.value) and found in str(info.value)
    with pytest.raises(PresetError, match="unknown preset 'classifier_gr'; did you mean 'classifier_gru'"):
        motionzoo.classify("classifier_gr", "take.bvh")
