"""The command line on own data: --joint-map, --min-shared, --truth-frames, errors that keep their hint."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import motionzoo
from motionzoo._io import load_yaml
from motionzoo.bvh import read_bvh
from motionzoo.cli import _shorten, main

TINY = ["units=8", "window=30", "step=15"]
CANONICAL_21 = {"Hips", "Spine1", "Spine2", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm",
                "LeftHand", "RightShoulder", "RightArm", "RightForeArm", "RightHand", "LeftUpLeg",
                "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"}


def test_shorten_cuts_the_middle_and_keeps_the_end():
    items = ", ".join(f"/data/takes/file_{i:03d}.bvh" for i in range(100))
    text = f"100 files differ: {items}. Pass --joints shared to keep the joints they share"
    short = _shorten(text, 300)
    assert len(short) <= 300 and " [...] " in short
    assert short.startswith("100 files differ: /data/takes/file_000.bvh, ")
    assert short.endswith("file_099.bvh. Pass --joints shared to keep the joints they share")
    assert _shorten("short\n  message", 300) == "short message"


@pytest.fixture(scope="module")
def mixed(bvh_dir):
    """Bandai-Namco (30 fps, first: the corpus's rate), CMU 3ds-Max names, CMU MotionBuilder names."""
    return [str(bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh"),
            str(bvh_dir / "cmu_bvh11" / "131_01.bvh"),
            str(bvh_dir / "xia_deep_motion_editing" / "angry_13_000.bvh")]


def test_errors_keep_their_fix_hint(bvh_dir, mixed, tmp_path, capsys):
    # the real skeleton-mismatch message, over many files
    bandai = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))[:40]
    rc = main(["train", "lstm1_small", "--data", *map(str, bandai), mixed[1], "--out",
               str(tmp_path / "a"), "--verbose", "0", *TINY])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("motionzoo train: error: 1 file(s) do not share the skeleton of ")
    assert "First difference, in " in err and "Pass joints='shared' (--joints shared)" in err
    assert err.endswith("(CMU, Mixamo, Bandai-Namco, LAFAN1, Unreal Engine) onto one set.")
    # the shared-joints refusal is longer than a line: cut in the middle, its hint kept
    rc = main(["train", "lstm1_small", "--data", *mixed, "--out", str(tmp_path / "b"), "--joints",
               "shared", "--verbose", "0", *TINY])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and " [...] " in err and len(err.split("error: ", 1)[1]) <= 1000
    assert "would keep only 3 of the 31 joints of" in err
    assert err.endswith("or pass min_shared=0 (--min-shared 0) to keep these 3 joints")


@pytest.mark.slow
def test_train_with_a_joint_map_then_generate_and_evaluate_with_it(bvh_dir, mixed, tmp_path, capsys):
    run = tmp_path / "run"
    with pytest.warns(UserWarning, match="keeps the 21 joints all 3 files share"):
        rc = main(["train", "lstm1_small", "--data", *mixed, "--out", str(run), "--joints", "shared",
                   "--joint-map", "auto", "--epochs", "1", "--quality-seeds", "0", "--verbose", "0",
                   *TINY])
    assert rc == 0, capsys.readouterr().err
    training = load_yaml((run / "config.yaml").read_text())["training"]
    assert training["joint_map"] == "auto" and training["joints"] == "shared"
    assert set(read_bvh(run / "skeleton.bvh").skeleton.names) == CANONICAL_21
    capsys.readouterr()

    # a raw CMU seed (MotionBuilder names) gets the run's recorded map
    out = tmp_path / "gen.npz"
    assert main(["generate", str(run), "--seed", str(bvh_dir / "cmu_fairmotion" / "01_01.bvh"),
                 "--frames", "5", "--out", str(out)]) == 0
    assert np.load(out)["positions"].shape[0] == 35
    # a map that does not cover the seed's names: the known families' map still finds the
    # model's joints (as for a model fitted in Python, which records no map)
    capsys.readouterr()
    assert main(["generate", str(run), "--seed", mixed[1], "--frames", "5", "--out", str(out),
                 "--joint-map", "bandai_namco"]) == 0
    assert np.load(out)["positions"].shape[0] > 5
    # a seed that no map gives the model's joints (19 joints): the mismatch keeps its hint
    few = str(bvh_dir / "pypi_bvhtoolbox" / "test_mocapbank.bvh")
    assert main(["generate", str(run), "--seed", few, "--frames", "5", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert f"{few} has a different skeleton from the model in {run}: it lacks joints" in err
    assert "(leave out --seed for the run's first held-out take)" in err and "preset_seed" not in err
    assert err.endswith("--joint-map map.yaml), or train a model on this skeleton (motionzoo train ENTRY "
                        "--data FILES)")
    # a bad map file: one line naming the file and the key
    bad = tmp_path / "bad.yaml"
    bad.write_text("LeftHip: LeftUpLeg\nLeftKnee:\n")
    capsys.readouterr()
    assert main(["generate", str(run), "--seed", mixed[1], "--frames", "5", "--out", str(out),
                 "--joint-map", str(bad)]) == 1
    assert (f"motionzoo generate: error: joint map {bad}: key 'LeftKnee': expected the new joint "
            f"name (a non-empty string), found nothing") in capsys.readouterr().err

    # evaluation takes of Xia's length (189 frames at 120 fps: 48 at the run's 30) and 40 frames
    takes = str(bvh_dir / "xia_deep_motion_editing" / "depressed_13_000.bvh")
    ev = tmp_path / "eval"
    assert main(["evaluate", str(run), "--data", takes, "--out", str(ev), "--n-frames", "40",
                 "--n-seeds", "2"]) == 1
    err = capsys.readouterr().err
    assert "no window of this dataset is followed by 40 frames" in err and "--truth-frames N" in err
    assert main(["evaluate", str(run), "--data", takes, "--out", str(ev), "--n-frames", "40",
                 "--truth-frames", "10", "--n-seeds", "2"]) == 0
    settings = json.loads((ev / "table.json").read_text())["settings"]
    assert settings["n_frames"] == 40 and settings["truth_frames"] == 10
    assert settings["fps"] == pytest.approx(30.0, rel=1e-3)
    assert set(json.loads((ev / "table.json").read_text())["joint_names"]) <= CANONICAL_21


def test_a_preset_refuses_a_seed_of_another_skeleton_pointing_to_its_own_clip(bvh_dir, tmp_path, capsys):
    seed = bvh_dir / "cmu_fairmotion" / "01_01.bvh"
    assert main(["generate", "--preset", "lstm3_long_small", "--seed", str(seed), "--frames", "5",
                 "--out", str(tmp_path / "p.npz")]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]   # after the licence line
    assert err.startswith(f"motionzoo generate: error: seed {seed} has a different skeleton from the "
                          f"model in lstm3_long_small: it lacks joints ")
    assert "(leave out --seed for the preset's own clip)" in err and "preset_seed" not in err
    assert not (tmp_path / "p.npz").exists()


def test_a_renamed_seeds_warnings_name_its_file(bvh_dir, tmp_path, monkeypatch):
    # a seed renamed by --joint-map reaches prepare_seed as a Motion: its warnings said "seed
    # Motion" where the errors already named the file
    import motionzoo.cli as cli

    take = bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh"
    renamed = tmp_path / "renamed.bvh"   # one joint named otherwise, and the map that undoes it
    renamed.write_text(take.read_text().replace("JOINT Chest\n", "JOINT Torso\n"))
    (tmp_path / "map.yaml").write_text("Torso: Chest\n")
    real = cli.prepare_seed

    def warning_prepare_seed(model, motion, **kwargs):   # as check_seed_skeleton warns a Motion
        assert isinstance(motion, motionzoo.Motion) and "Chest" in motion.skeleton.names
        warnings.warn("generate: seed Motion: 3 of 20 bones differ from the model's skeleton", UserWarning)
        return real(model, motion, **kwargs)

    monkeypatch.setattr(cli, "prepare_seed", warning_prepare_seed)
    with pytest.warns(UserWarning, match=rf"^generate: {renamed}: 3 of 20 bones differ"):
        assert main(["generate", "--preset", "lstm3_long_small", "--seed", str(renamed), "--joint-map",
                     str(tmp_path / "map.yaml"), "--frames", "2", "--out", str(tmp_path / "w.npz")]) == 0


def test_a_seed_named_as_the_model_is_not_renamed_away_by_joint_map(bvh_dir, tmp_path, capsys):
    # before: --joint-map auto renamed a Bandai-Namco seed onto the canonical names, which the
    # Bandai-trained preset does not have, and generation was refused
    seed = str(bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh")
    out = tmp_path / "w.npz"
    assert main(["generate", "--preset", "lstm3_long_small", "--seed", seed, "--joint-map", "auto",
                 "--frames", "3", "--out", str(out)]) == 0
    assert np.load(out)["positions"].shape[0] == 63


def test_evaluate_does_not_rename_data_named_as_the_model_away(bvh_dir, tmp_path):
    # before: --joint-map auto renamed Bandai-Namco takes onto the canonical names and the Bandai
    # preset's joints were "not found"
    folder = bvh_dir / "bandai_namco_dataset1"
    takes = [str(folder / "dataset-1_walk_not-confident_001.bvh"), str(folder / "dataset-1_walk_sad_002.bvh")]
    out = tmp_path / "eval"
    assert main(["evaluate", "--preset", "lstm3_long_small", "--data", *takes, "--joint-map", "auto",
                 "--out", str(out), "--n-frames", "20", "--n-seeds", "2", "--allow-overlap"]) == 0
    table = json.loads((out / "table.json").read_text())
    assert table["settings"]["n_seeds"] == 2 and "lstm3_long_small" in table["table"]


def test_evaluate_data_of_another_skeleton_gets_one_line_saying_what_to_do(bvh_dir, tmp_path, capsys):
    cmu = str(bvh_dir / "cmu_bvh11" / "131_01.bvh")
    for extra, tried in (([], "also under the known families' names (--joint-map auto, tried)"),
                         (["--joint-map", "cmu"], "also with --joint-map cmu")):
        rc = main(["evaluate", "--preset", "lstm3_long_small", "--data", cmu, *extra,
                   "--out", str(tmp_path / "eval"), "--n-frames", "20", "--n-seeds", "2"])
        err = capsys.readouterr().err.strip().splitlines()[-1]   # after the licence, once a process
        assert rc == 1
        assert err.startswith(f"motionzoo evaluate: error: {cmu}: ")
        assert "of the 22 joints of the model lstm3_long_small are not in it (joint_Root, " in err
        assert f"another skeleton, {tried}. Evaluate lstm3_long_small on takes of its own skeleton" in err
        assert not (tmp_path / "eval").exists()


def test_evaluate_renames_data_of_another_naming_onto_the_run_with_the_known_maps(bvh_dir, tmp_path):
    # a run on CMU takes with 3ds-Max names, scored on a take with MotionBuilder names: the known
    # families' map gives the run's joints (before: their joints were 'not found')
    run = tmp_path / "run"
    folder = bvh_dir / "cmu_bvh11"
    assert main(["train", "lstm1_small", "--data", str(folder / "131_01.bvh"), str(folder / "131_03.bvh"),
                 "--out", str(run), "--epochs", "1", "--quality-seeds", "0", "--verbose", "0",
                 "units=8", "window=30", "step=15"]) == 0
    out = tmp_path / "eval"
    assert main(["evaluate", str(run), "--data", str(bvh_dir / "cmu_fairmotion" / "01_01.bvh"),
                 "--out", str(out), "--n-frames", "20", "--n-seeds", "2"]) == 0
    table = json.loads((out / "table.json").read_text())
    assert table["settings"]["n_seeds"] == 2 and np.isfinite(table["table"]["lstm1_small"]["IJV_avg"])
    # and continues such a take (written under the names the model knows, as with --joint-map)
    gen = tmp_path / "gen.bvh"
    assert main(["generate", str(run), "--seed", str(bvh_dir / "cmu_fairmotion" / "01_01.bvh"),
                 "--frames", "3", "--out", str(gen)]) == 0
    assert read_bvh(gen).n_frames == 30 + 3
