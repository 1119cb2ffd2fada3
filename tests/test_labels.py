"""Labels per take: the Bandai presets over real file names, CSV/JSON tables, errors, configs,
and the label ids a MotionSequence carries per window (and per batch) through splits."""
from __future__ import annotations

import configparser
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from motionzoo.data import LabelError, MotionSequence, TakeLabels, label_presets, resolve_labels, split
from motionzoo.data.manifests import read_manifest

REPO_ROOT = Path(__file__).resolve().parents[1]

# data/bvh/README.md, "The whole of Bandai-Namco dataset 1": takes per content
BANDAI_CONTENTS = {"bow": 15, "bye": 15, "byebye": 15, "call": 2, "dance-short": 1, "dash": 15,
                   "guide": 15, "kick": 1, "punch": 2, "respond": 1, "run": 15, "slash": 2,
                   "walk": 30, "walk-back": 15, "walk-left": 15, "walk-right": 15}
BANDAI_STYLES = {"normal": 20, **{s: 11 for s in (
    "active", "angry", "childish", "chimpira", "feminine", "giant", "happy", "masculinity",
    "musical", "not-confident", "old", "proud", "sad", "tired")}}
THREE = ["dataset-1_walk_normal_001.bvh", "dataset-1_bow_normal_001.bvh", "dataset-1_run_old_001.bvh"]


def _manifest_names(stem):
    return [Path(rel).name for rel, _, _ in read_manifest(stem)["files"]]


# ------------------------------------------------------------------ presets
def test_bandai_preset_labels_all_174_real_takes_as_the_data_readme_counts(bvh_dir):
    files = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))
    assert len(files) == 174
    labels = TakeLabels.from_preset("bandai")
    per_file = [labels.labels_for(f) for f in files]
    assert Counter(r["content"] for r in per_file) == BANDAI_CONTENTS
    assert Counter(r["style"] for r in per_file) == BANDAI_STYLES
    assert labels.n_labels == {"content": 16, "style": 15}
    # the shipped vocabularies are exactly the data's labels, sorted
    assert labels.vocabularies == {"content": sorted(BANDAI_CONTENTS), "style": sorted(BANDAI_STYLES)}
    assert labels.vocabularies["content"][12:] == ["walk", "walk-back", "walk-left", "walk-right"]
    ids = labels.file_ids(files)
    assert ids["content"].dtype == np.int64 and ids["content"].shape == (174,)
    assert np.bincount(ids["style"]).tolist() == [BANDAI_STYLES[s] for s in sorted(BANDAI_STYLES)]
    # walk's 30 takes: two per style
    walk = ids["content"] == labels.encode("content", "walk")
    assert np.bincount(ids["style"][walk]).tolist() == [2] * 15
    # fitting on the files learns the same vocabularies the preset fixes
    learnt = TakeLabels(labels.pattern).fit(files)
    assert learnt.vocabularies == labels.vocabularies


def test_bandai_presets_agree_with_the_packaged_manifests():
    assert label_presets() == ["bandai", "bandai_2"]
    one = _manifest_names("bandai_namco_dataset1")
    assert len(one) == 174 and "dataset-1_dance-long_normal_001.bvh" not in one
    b1 = TakeLabels.from_preset("bandai")
    assert Counter(b1.labels_for(n)["content"] for n in one) == BANDAI_CONTENTS
    two = _manifest_names("bandai_namco_dataset2")
    b2 = TakeLabels.from_preset("bandai_2")
    learnt = TakeLabels(b2.pattern).fit(two)
    assert learnt.vocabularies == b2.vocabularies
    assert b2.n_labels == {"content": 10, "style": 7} and len(two) == 2902
    per_file = [b2.labels_for(n) for n in two]
    assert Counter(r["content"] for r in per_file) == {
        "raise-up-both-hands": 434, "raise-up-left-hand": 444, "raise-up-right-hand": 437, "run": 317,
        "walk": 175, "walk-turn-left": 236, "walk-turn-right": 234, "wave-both-hands": 208,
        "wave-left-hand": 209, "wave-right-hand": 208}
    styles = {c: {r["style"] for r in per_file if r["content"] == c} for c in b2.vocabularies["content"]}
    assert all(len(s) == 7 for s in styles.values())
    # the take stored outside git is not in dataset 1's vocabulary: a clear error
    with pytest.raises(LabelError, match=r"unknown content label 'dance-long' \(file x/dataset-1_dance-long"
                                         r"_normal_001.bvh\)\. Did you mean 'dance-short'\? The known "
                                         r"content labels: bow, bye, byebye, call, dance-short,"):
        b1.labels_for("x/dataset-1_dance-long_normal_001.bvh")
    # dataset 2's names are not dataset 1's
    with pytest.raises(LabelError, match="does not match the labels pattern .* \\(preset 'bandai'\\)"):
        b1.labels_for(two[0])


def test_the_presets_file_ships_as_package_data():
    cfg = configparser.ConfigParser()
    cfg.read(REPO_ROOT / "setup.cfg")
    assert "data/label_presets.yaml" in cfg["options.package_data"]["motionzoo"].split()
    assert "include motionzoo/data/label_presets.yaml" in (REPO_ROOT / "MANIFEST.in").read_text().splitlines()


# ------------------------------------------------------------------ tables
ROWS = {"walk_01.bvh": {"gait": "walk", "mood": "happy"},
        "s2/walk_01.bvh": {"gait": "walk", "mood": "sad"},
        "run_03.bvh": {"gait": "run", "mood": "happy"},
        "crawl_01.bvh": {"gait": "crawl", "mood": "tired"}}


def _csv(path, rows=ROWS):
    lines = ["file,gait,mood"] + [f"{f},{r['gait']},{r['mood']}" for f, r in rows.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_csv_and_both_json_forms_give_the_same_labels_and_ids(tmp_path):
    csv_path = _csv(tmp_path / "labels.csv")
    (tmp_path / "map.json").write_text(json.dumps(ROWS), encoding="utf-8")
    (tmp_path / "rows.json").write_text(json.dumps([{"file": f, **r} for f, r in ROWS.items()]),
                                        encoding="utf-8")
    files = ["/data/s1/walk_01.bvh", "/data/s2/walk_01.bvh", "run_03.bvh"]
    got = []
    for spec in (csv_path, str(tmp_path / "map.json"), tmp_path / "rows.json", ROWS):
        labels = resolve_labels(spec) if not isinstance(spec, dict) else TakeLabels(table=spec)
        assert labels.kind == "table" and labels.fields == ("gait", "mood")
        labels.fit()   # a table's vocabularies: all its rows, not only the files read
        assert labels.vocabularies == {"gait": ["crawl", "run", "walk"], "mood": ["happy", "sad", "tired"]}
        ids = labels.file_ids(files)
        got.append({f: v.tolist() for f, v in ids.items()})
        # a bare file name matches in any folder; a row with a folder wins where it fits
        assert labels.labels_for("/data/s1/walk_01.bvh") == {"gait": "walk", "mood": "happy"}
        assert labels.labels_for("C:\\mocap\\s2\\walk_01.bvh") == {"gait": "walk", "mood": "sad"}
    assert got == [{"gait": [2, 2, 1], "mood": [0, 1, 0]}] * 4
    # fitting on files learns only theirs
    assert TakeLabels(table=csv_path).fit(files).vocabularies == {"gait": ["run", "walk"],
                                                                  "mood": ["happy", "sad"]}


def test_a_table_config_keeps_working_when_the_table_is_gone(tmp_path):
    csv_path = _csv(tmp_path / "labels.csv")
    labels = TakeLabels(table=csv_path).fit()
    cfg = labels.get_config()
    assert cfg == {"preset": None, "pattern": None, "table": str(csv_path),
                   "vocabularies": {"gait": ["crawl", "run", "walk"], "mood": ["happy", "sad", "tired"]}}
    csv_path.unlink()
    back = TakeLabels.from_config(json.loads(json.dumps(cfg)))
    assert back.fields == ("gait", "mood")
    assert back.encode("mood", "tired") == 2 and back.decode("gait", [0, 2]) == ["crawl", "walk"]
    with pytest.raises(LabelError, match=f"labels table {csv_path}: the file does not exist"):
        back.labels_for("run_03.bvh")


# ------------------------------------------------------------------ configs
@pytest.mark.parametrize("make", [
    lambda: TakeLabels.from_preset("bandai"),
    lambda: TakeLabels(r"^(?P<subject>[0-9]+)_(?P<trial>[0-9]+)\.bvh$").fit(["01_02.bvh", "07_01.bvh"]),
    lambda: TakeLabels(table=ROWS).fit(),
    lambda: TakeLabels(r"(?P<take>[0-9]+)"),   # not fitted yet
])
def test_get_config_round_trips_through_json(make):
    labels = make()
    cfg = labels.get_config()
    back = TakeLabels.from_config(json.loads(json.dumps(cfg)))
    assert back.get_config() == cfg and back.fields == labels.fields and back.fitted == labels.fitted
    assert resolve_labels(cfg).get_config() == cfg
    if labels.fitted:
        assert back.vocabularies == labels.vocabularies
        for field, vocab in labels.vocabularies.items():
            ids = np.arange(len(vocab))
            assert back.encode(field, back.decode(field, ids)).tolist() == ids.tolist()


def test_a_saved_vocabulary_wins_over_the_presets_and_the_preset_name_alone_resolves():
    cfg = {"preset": "bandai", "vocabularies": {"content": ["run", "walk"], "style": ["old"]}}
    labels = TakeLabels.from_config(cfg)
    assert labels.preset == "bandai"
    assert labels.file_ids(["dataset-1_walk_old_002.bvh"])["content"].tolist() == [1]
    assert TakeLabels.from_config({"preset": "bandai"}).n_labels == {"content": 16, "style": 15}
    assert repr(labels) == "TakeLabels(preset='bandai'; content: 2, style: 1)"


# ------------------------------------------------------------------ errors
def test_errors_name_the_file_the_source_and_the_known_labels(tmp_path):
    csv_path = _csv(tmp_path / "labels.csv")
    table = TakeLabels(table=csv_path).fit()
    with pytest.raises(LabelError, match=f"^/data/jump_01.bvh: not in the labels table {csv_path} "
                                         r"\(4 files listed, e.g. walk_01.bvh, s2/walk_01.bvh, run_03.bvh "
                                         r"and 1 more\); add a row for it$"):
        table.labels_for("/data/jump_01.bvh")
    pattern = TakeLabels(r"^(?P<subject>[0-9]+)_[0-9]+\.bvh$")
    with pytest.raises(LabelError, match=r"^d/walk.bvh: the file name 'walk.bvh' does not match the "
                                         r"labels pattern '\^\(\?P<subject>"):
        pattern.fit(["01_01.bvh", "d/walk.bvh"])
    with pytest.raises(LabelError, match=r"not known yet; call fit\(files\)"):
        pattern.encode("subject", "01")
    with pytest.raises(LabelError, match=r"^unknown mood label 'hapy'\. Did you mean 'happy'\? The known "
                                         r"mood labels: happy, sad, tired$"):
        table.encode("mood", ["sad", "hapy"])
    with pytest.raises(LabelError, match=r"^unknown label field 'moods'\. Did you mean 'mood'\? The "
                                         r"fields are: gait, mood$"):
        table.encode("moods", "sad")
    with pytest.raises(LabelError, match=r"^gait label id 3 is out of range: expected 0 to 2 "
                                         r"\(3 gait labels\)$"):
        table.decode("gait", np.array([0, 3]))
    with pytest.raises(LabelError, match="unknown labels preset 'bandia'. Did you mean 'bandai'"):
        TakeLabels.from_preset("bandia")
    with pytest.raises(LabelError, match=r"unknown labels 'bandia'\. Did you mean 'bandai'.*Expected a "
                                         r"preset \(bandai, bandai_2\)"):
        resolve_labels("bandia")
    with pytest.raises(LabelError, match=f"labels table {tmp_path / 'no.csv'}: the file does not exist"):
        resolve_labels(tmp_path / "no.csv")
    with pytest.raises(LabelError, match="has no named group"):
        TakeLabels(r"[0-9]+")
    with pytest.raises(LabelError, match=r"does not compile"):
        TakeLabels(r"(?P<a>[0-9]+")
    with pytest.raises(LabelError, match="either pattern= .* not both"):
        TakeLabels("(?P<a>x)", table=ROWS)
    with pytest.raises(LabelError, match=r"unknown key\(s\) \['regex'\]"):
        resolve_labels({"regex": "(?P<a>x)"})
    with pytest.raises(LabelError, match=r"vocabularies for fields \['a'\], expected the fields "
                                         r"\['subject'\]"):
        TakeLabels(r"(?P<subject>[0-9]+)", vocabularies={"a": ["x"]})


@pytest.mark.parametrize("text, message", [
    ("name,gait\nwalk.bvh,walk\n", r"line 1: expected the header file,FIELD,\.\.\. .* found 'name,gait'"),
    ("file\nwalk.bvh\n", "line 1: expected the header file,FIELD"),
    ("file,gait,gait\nwalk.bvh,walk,walk\n", r"line 1: column\(s\) \['gait'\] appear twice"),
    ("file,gait\nwalk.bvh,walk\nrun.bvh\n", r"line 3: 1 values, expected 2 \(file,gait\)"),
    ("file,gait\nwalk.bvh,walk\n\nwalk.bvh,run\n", "file 'walk.bvh' is listed twice \\(line 2 and line 4\\)"),
    ("file,gait\nwalk.bvh, \n", r"line 2 \(walk.bvh\): field 'gait' is empty"),
    ("", "the file is empty"),
])
def test_bad_csv_tables_name_the_file_and_the_line(tmp_path, text, message):
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(LabelError, match=f"labels table {path}: {message}"):
        TakeLabels(table=path).fit()


def test_bad_json_tables_name_the_row(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps([{"file": "a.bvh", "gait": "walk"}, {"file": "b.bvh", "mood": "sad"}]))
    with pytest.raises(LabelError, match=r"row 1 \(b.bvh\): fields \['mood'\], expected \['gait'\] "
                                         r"\(missing \['gait'\]\) \(unexpected \['mood'\]\)"):
        TakeLabels(table=path).fit()
    path.write_text(json.dumps({"a.bvh": {"gait": None}}))
    with pytest.raises(LabelError, match=r"entry 'a.bvh' \(a.bvh\): field 'gait': expected a label "
                                         r"\(a string\), found nothing"):
        TakeLabels(table=path).fit()
    path.write_text("{oops")
    with pytest.raises(LabelError, match=f"labels table {path}: line 1, column 2"):
        TakeLabels(table=path).fit()


# ------------------------------------------------------------------ MotionSequence
@pytest.fixture(scope="module")
def three(bvh_dir):
    return [str(bvh_dir / "bandai_namco_dataset1" / n) for n in THREE]


def test_a_sequence_of_real_bandai_takes_carries_label_ids_per_window(three):
    ds = MotionSequence(three, window=30, step=15, batch_size=8, seed=3, cache_dir=False,
                        labels="bandai")
    assert ds.label_vocabularies == TakeLabels.from_preset("bandai").vocabularies
    fi, _ = ds.index
    names = [Path(f).name for f in ds.files]
    assert names == THREE
    expected = {"content": np.array([12, 0, 10])[fi], "style": np.array([9, 9, 11])[fi]}
    got = ds.window_labels
    assert set(got) == {"content", "style"}
    for field in got:
        assert got[field].dtype == np.int64 and got[field].shape == (ds.n_windows,)
        np.testing.assert_array_equal(got[field], expected[field])
    # per file: walk 195 frames, bow 138, run 102 -> (F - 31) // 15 + 1 windows
    assert np.bincount(fi).tolist() == [11, 8, 5]
    assert ds.labels.decode("content", got["content"][[0, 11, 19]]) == ["walk", "bow", "run"]
    assert "labels=content+style" in repr(ds)


def test_batch_labels_follow_the_shuffled_windows_row_for_row(three):
    kw = dict(window=30, step=15, batch_size=8, cache_dir=False, normalize=False)
    ds = MotionSequence(three, seed=3, labels="bandai", **kw)
    ordered = MotionSequence(three, shuffle=False, **kw)
    every = np.concatenate([ordered[i][0] for i in range(len(ordered))])   # window j is row j
    labels = ds.window_labels
    for epoch in range(2):
        for i in range(len(ds)):
            X, _ = ds[i]
            rows = [int(np.flatnonzero((every == x).all(axis=(1, 2)))[0]) for x in X]
            got = ds.batch_labels(i)
            for field in labels:
                np.testing.assert_array_equal(got[field], labels[field][rows])
        ds.on_epoch_end()
    shard = ds.sharded(1, 2)
    assert shard.label_vocabularies == ds.label_vocabularies
    assert shard.batch_labels(-1)["style"].shape == (len(shard[-1][0]),)


def test_without_labels_batches_are_unchanged(three):
    kw = dict(window=30, step=15, batch_size=8, seed=5, cache_dir=False)
    plain = MotionSequence(three, **kw)
    labelled = MotionSequence(three, labels="bandai", **kw)
    assert plain.labels is None and plain.window_labels == {} and plain.label_vocabularies == {}
    assert plain.batch_labels(0) == {} and "labels=" not in repr(plain)
    for i in range(len(plain)):
        a, b = plain[i], labelled[i]
        assert type(a) is tuple and len(a) == len(b) == 2
        for u, v in zip(a, b):
            assert u.dtype == v.dtype and u.tobytes() == v.tobytes()


def test_split_by_file_labels_follow_each_parts_files():
    rng = np.random.default_rng(0)
    arrays = [np.cumsum(rng.standard_normal((n, 6)), axis=0).astype(np.float32)
              for n in (120, 90, 150, 60, 110, 100)]
    gaits = ["walk", "run", "walk", "crawl", "run", "hop"]
    table = {f"array[{i}]": {"gait": g, "take": str(i)} for i, g in enumerate(gaits)}
    labels = TakeLabels(table=table)
    parts = split(arrays, val=0.15, test=0.15, by="file", window=20, step=10, seed=1, labels=labels)
    assert all(p is not None for p in parts)
    seen = set()
    for part in parts:
        assert part.labels is labels   # one object: one vocabulary for every part
        fi, _ = part.index
        got = part.window_labels
        np.testing.assert_array_equal(got["take"], np.array(labels.encode("take", [str(f) for f in fi])))
        assert labels.decode("gait", got["gait"]) == [gaits[f] for f in fi]
        seen |= set(fi.tolist())
    assert seen == set(range(6)) and labels.vocabularies["gait"] == ["crawl", "hop", "run", "walk"]
    # a pattern is fitted on every file read, whichever part holds them
    train, val, test = split(arrays, val=0.15, test=0.15, by="file", window=20, step=10, seed=1,
                             labels={"pattern": r"\[(?P<index>[0-9])\]"})
    assert train.label_vocabularies == test.label_vocabularies == {"index": [str(i) for i in range(6)]}
    # a MotionSequence given to split passes its labels on
    again = split(train, val=0.2, test=0, by="file", seed=2)[0]
    assert again.labels is train.labels


# ------------------------------------------------------------------ mirror
def test_bandai_mirror_swaps_walk_left_and_right_and_nothing_else():
    labels = TakeLabels.from_preset("bandai")
    m = labels.mirror_ids("content")
    vocab = labels.vocabularies["content"]
    left, right = vocab.index("walk-left"), vocab.index("walk-right")
    expected = np.arange(16)
    expected[[left, right]] = [right, left]
    np.testing.assert_array_equal(m, expected)
    assert m.dtype == np.int64 and (m[m] == np.arange(16)).all()   # an involution
    np.testing.assert_array_equal(labels.mirror_ids("style"), np.arange(15))
    assert labels.mirror == {"content": {"walk-left": "walk-right", "walk-right": "walk-left"}}
    two = TakeLabels.from_preset("bandai_2")
    assert two.decode("content", two.mirror_ids("content")[two.encode("content", [
        "wave-left-hand", "walk-turn-right", "raise-up-left-hand", "run"])]) == [
        "wave-right-hand", "walk-turn-left", "raise-up-right-hand", "run"]


def test_mirror_round_trips_through_the_config_and_a_config_without_it_reads_as_before():
    labels = TakeLabels(r"(?P<gait>[a-z-]+)_", vocabularies={"gait": ["hop-left", "hop-right", "run"]},
                        mirror={"gait": {"hop-right": "hop-left"}})
    cfg = json.loads(json.dumps(labels.get_config()))
    assert cfg["mirror"] == {"gait": {"hop-left": "hop-right", "hop-right": "hop-left"}}
    back = TakeLabels.from_config(cfg)
    assert back.mirror_ids("gait").tolist() == [1, 0, 2] and back.get_config() == cfg
    # no mirror: no key (configs recorded before mirrors existed compare equal)
    plain = TakeLabels(r"(?P<gait>[a-z-]+)_", vocabularies={"gait": ["run"]})
    assert "mirror" not in plain.get_config() and plain.mirror_ids("gait").tolist() == [0]
    # a preset's config alone keeps the preset's mirror; an explicit empty one removes it
    assert TakeLabels.from_config({"preset": "bandai"}).mirror == labels_mirror_bandai()
    assert TakeLabels.from_config({"preset": "bandai", "mirror": {}}).mirror == {}


def labels_mirror_bandai():
    return {"content": {"walk-left": "walk-right", "walk-right": "walk-left"}}


def test_mirror_errors_name_the_labels():
    with pytest.raises(LabelError, match=r"maps 'a' to both 'b' and 'c'"):
        TakeLabels(r"(?P<g>[a-z])_", mirror={"g": {"a": "b", "c": "a"}})
    with pytest.raises(LabelError, match=r"mirror must be a mapping"):
        TakeLabels(r"(?P<g>[a-z])_", mirror=["a", "b"])
    labels = TakeLabels(r"(?P<g>[a-z]+)_", vocabularies={"g": ["left", "run"]},
                        mirror={"g": {"left": "right"}})
    with pytest.raises(LabelError, match=r"'right' is not a g label; the known g labels: left, run"):
        labels.mirror_ids("g")
    with pytest.raises(LabelError, match=r"unknown label field 'h'"):
        labels.mirror_ids("h")
