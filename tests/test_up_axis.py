"""Up axes: detection from the skeleton, exact conversion, and a Z-up seed that stays upright."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import REAL_FAMILIES
from motionzoo.bvh import read_bvh
from motionzoo.bvh.axes import (
    UpAxisError,
    detect_up_axis,
    resolve_up_axis,
    rotate_positions,
    rotate_skeleton,
    up_rotation,
)
from motionzoo.bvh.ik import positions_to_bvh

BANDAI = "bandai_namco_dataset1/dataset-1_walk_normal_001.bvh"


def test_up_rotation_is_exact_and_undoes_blender():
    for src in ("x", "y", "z", "-x", "-y", "-z"):
        for dst in ("x", "y", "z"):
            R = up_rotation(src, dst)
            a = np.zeros(3)
            a["xyz".index(src[-1])] = -1.0 if src.startswith("-") else 1.0
            b = np.zeros(3)
            b["xyz".index(dst)] = 1.0
            assert np.array_equal(R @ a, b)
            assert np.array_equal(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
            assert set(np.abs(R).ravel()) == {0.0, 1.0}        # values only permuted and negated
    # Blender reads BVH (x, y, z) as its (x, -z, y) and exports that: Z-up -> Y-up undoes it
    p = np.array([1.5, 2.5, 3.5])
    blender = np.array([p[0], -p[2], p[1]])
    assert np.array_equal(up_rotation("z", "y") @ blender, p)
    with pytest.raises(ValueError, match="up axis"):
        up_rotation("w", "y")


@pytest.mark.parametrize("rel", [f for f, _ in REAL_FAMILIES])
@pytest.mark.parametrize("axis", ["y", "z", "x", "-z"])
def test_detects_every_family_in_every_orientation(bvh_dir, rel, axis):
    motion = read_bvh(bvh_dir / rel)
    sk = motion.skeleton
    pos = rotate_positions(motion.positions()[:60], up_rotation("y", axis))
    found, tilt = detect_up_axis(pos, sk.parents, sk.names)
    assert found == axis and tilt < 40
    # names are a help, not a need
    assert detect_up_axis(pos, sk.parents)[0] == axis


@pytest.mark.parametrize("axis", ["y", "z", "-z"])
def test_detects_an_unreal_mannequin_whose_root_branches_into_ik_bones(bvh_dir, axis):
    import warnings

    from conftest import unreal4_skeleton
    from motionzoo.data.retarget import retarget

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ue = retarget(read_bvh(bvh_dir / BANDAI)[:60], unreal4_skeleton())
    pos = rotate_positions(ue.positions(), up_rotation("y", axis))
    # its root (on the ground) branches into the pelvis and ik_foot_root: by names, the pelvis
    # is found and the IK bone is no foot (before: "-z" for a Y-up take)
    assert detect_up_axis(pos, ue.skeleton.parents, ue.skeleton.names)[0] == axis


def test_undetectable_axis_says_which_option(bvh_dir):
    motion = read_bvh(bvh_dir / BANDAI)
    sk = motion.skeleton
    pos = motion.positions()[:30]
    # halfway between y and z: no axis is near enough
    c, s = np.cos(np.radians(45)), np.sin(np.radians(45))
    tilted = rotate_positions(pos, np.array([[1, 0, 0], [0, c, -s], [0, s, c]]))
    with pytest.raises(UpAxisError) as err:
        resolve_up_axis("auto", tilted, sk.parents, sk.names, label="seed x.bvh", option="--up")
    msg = str(err.value)
    assert "\n" not in msg and "seed x.bvh" in msg and "--up=y, z or x" in msg and "nearest axis" in msg
    assert resolve_up_axis("z", tilted, sk.parents) == "z"          # said, not detected


def _zup_copy(bvh_dir, tmp_path, axis="z"):
    """The Bandai take as Blender exports it: rotated to Z-up (or another axis), offsets and all."""
    motion = read_bvh(bvh_dir / BANDAI)
    R = up_rotation("y", axis)
    path = tmp_path / f"walk_{axis}up.bvh"
    positions_to_bvh(rotate_positions(motion.positions(), R), rotate_skeleton(motion.skeleton, R), path,
                     frame_time=motion.frame_time, reference=False)
    return path


def _hips_steps(motion, seed_frames):
    hips = motion.positions()[:, motion.skeleton.index("Hips")]
    step = np.linalg.norm(np.diff(hips, axis=0), axis=1)
    return hips, step[seed_frames - 1], np.median(step[:seed_frames - 1]), np.median(step[seed_frames:])


@pytest.mark.parametrize("axis", ["z", "x"])
def test_zup_seed_stays_upright_with_no_jump(bvh_dir, tmp_path, axis):
    import motionzoo
    from motionzoo.synthesis import prepare_seed

    model = motionzoo.load("lstm3_long_small")
    path = _zup_copy(bvh_dir, tmp_path, axis)
    sw = prepare_seed(model, path)
    assert (sw.up_axis, sw.model_up_axis, sw.converted) == (axis, "y", True)
    T = len(sw.frames)
    out = motionzoo.generate(model, path, 200, include_seed=True)
    assert out.n_frames == T + 200
    hips, jump, seed_step, gen_step = _hips_steps(out, T)
    # upright in the seed's axes (z up) from the first seed frame to the last generated one
    assert detect_up_axis(out.positions()[:T], out.skeleton.parents)[0] == axis
    assert detect_up_axis(out.positions()[T:], out.skeleton.parents)[0] == axis
    up = "xyz".index(axis)
    assert 80 < hips[:, up].min() and hips[:, up].max() < 105
    # no jump at the boundary: one step like the steps around it (before: about 62 cm)
    assert jump < 3 * max(seed_step, gen_step), (jump, seed_step, gen_step)
    # the seed frames come back as the file has them, and joint_Root keeps its (zero) rotation
    seed = read_bvh(path)
    ext = float(np.ptp(seed.positions().reshape(-1, 3), axis=0).max())
    np.testing.assert_allclose(out.positions()[:T], seed.positions()[sw.seed_frames], atol=1e-4 * ext)
    assert np.abs(out.channels[:, 3:6]).max() <= 1e-6
    np.testing.assert_allclose(out.skeleton.offsets[1], seed.skeleton.offsets[1], atol=1e-9)
    # said wrongly (y), it jumps: the defect this guards against
    wrong = motionzoo.generate(model, path, 30, include_seed=True, up_axis="y")
    assert _hips_steps(wrong, T)[1] > 30


def test_cli_generate_up(bvh_dir, tmp_path, capsys):
    from motionzoo.cli import main

    path = _zup_copy(bvh_dir, tmp_path)
    out = tmp_path / "gen.bvh"
    assert main(["generate", "--preset", "lstm3_long_small", "--seed", str(path), "--frames", "30",
                 "--out", str(out)]) == 0
    assert "stands along z" in capsys.readouterr().out
    gen = read_bvh(out)
    assert detect_up_axis(gen.positions(), gen.skeleton.parents)[0] == "z"
    assert main(["generate", "--preset", "lstm3_long_small", "--seed", str(path), "--frames", "30",
                 "--up", "z", "--out", str(tmp_path / "gen.npz")]) == 0
    from motionzoo.synthesis import load_npz

    npz = load_npz(tmp_path / "gen.npz")
    assert detect_up_axis(npz["positions"], gen.skeleton.parents)[0] == "z"


def _turned_copy(src, dst, axis):
    motion = read_bvh(src)
    R = up_rotation("y", axis)
    positions_to_bvh(rotate_positions(motion.positions(), R), rotate_skeleton(motion.skeleton, R), dst,
                     frame_time=motion.frame_time, reference=False)
    return dst


def test_training_data_stand_along_one_axis(bvh_dir, tmp_path):
    from motionzoo.data import MotionSequence
    from motionzoo.data.sequence import turn_up_axis

    d = bvh_dir / "bandai_namco_dataset1"
    ys = [d / "dataset-1_walk_normal_001.bvh", d / "dataset-1_walk_happy_001.bvh"]
    z = _turned_copy(d / "dataset-1_walk_sad_001.bvh", tmp_path / "sad_zup.bvh", "z")
    with pytest.warns(UserWarning,
                      match=r"1 file\(s\) stand along another axis than the y.*sad_zup.bvh \(z\)"):
        mixed = MotionSequence([*ys, z], window=30, step=30, shuffle=False, normalize=False, cache_dir=False)
    assert mixed.up_axis == "y"
    original = MotionSequence([d / "dataset-1_walk_sad_001.bvh"], window=30, step=30, shuffle=False,
                              normalize=False, cache_dir=False)
    np.testing.assert_allclose(mixed._store.arrays[2], original._store.arrays[0], atol=1e-3)
    # a corpus that all stands along z trains along z (as the model's conventions then say)
    zs = [_turned_copy(p, tmp_path / f"{p.stem}_z.bvh", "z") for p in ys]
    zseq = MotionSequence(zs, window=30, step=30, normalize=False, cache_dir=False)
    assert zseq.up_axis == "z"
    said = MotionSequence(zs, window=30, step=30, normalize=False, cache_dir=False, up_axis="y")
    assert said.up_axis == "y"
    # evaluation data are turned into the model's axis
    turn_up_axis(zseq, "y")
    assert zseq.up_axis == "y"
    y_only = MotionSequence(ys, window=30, step=30, normalize=False, cache_dir=False)
    np.testing.assert_allclose(zseq._store.arrays[0], y_only._store.arrays[0], atol=1e-3)


@pytest.mark.slow
def test_cli_trains_generates_and_evaluates_along_the_datas_axis(synthetic_paths, tmp_path):
    import yaml

    import motionzoo
    from motionzoo.cli import main

    zs = [str(_turned_copy(p, tmp_path / f"z{i}.bvh", "z")) for i, p in enumerate(synthetic_paths)]
    run = tmp_path / "run"
    assert main(["train", "lstm1_small", "--data", *zs, "--out", str(run), "--epochs", "1", "--verbose",
                 "0", "--up", "auto", "units=8", "window=30", "step=15"]) == 0
    assert yaml.safe_load((run / "config.yaml").read_text())["config"]["data"]["up_axis"] == "auto"
    model = motionzoo.load(run)
    assert model.conventions.up_axis == "z"
    # a Y-up seed is turned into the model's z and written back y-up
    out = tmp_path / "gen.bvh"
    assert main(["generate", str(run), "--seed", synthetic_paths[0], "--frames", "20",
                 "--out", str(out)]) == 0
    gen = read_bvh(out)
    assert detect_up_axis(gen.positions(), gen.skeleton.parents, gen.skeleton.names)[0] == "y"
    # Y-up evaluation data are turned into the model's axis
    assert main(["evaluate", str(run), "--data", *synthetic_paths[:2], "--out", str(tmp_path / "ev"),
                 "--n-frames", "10", "--n-seeds", "2", "--allow-overlap"]) == 0


def test_cli_refuses_a_seed_whose_axis_cannot_be_told(bvh_dir, tmp_path, capsys):
    from motionzoo.cli import main

    motion = read_bvh(bvh_dir / BANDAI)
    c, s = np.cos(np.radians(45)), np.sin(np.radians(45))
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    path = tmp_path / "tilted.bvh"
    positions_to_bvh(rotate_positions(motion.positions(), R), rotate_skeleton(motion.skeleton, R), path,
                     frame_time=motion.frame_time, reference=False)
    out = tmp_path / "gen.bvh"
    rc = main(["generate", "--preset", "lstm3_long_small", "--seed", str(path), "--frames", "10",
               "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert rc != 0 and not out.exists()
    assert len(err) == 1 and "--up y, z or x" in err[0] and "nearest axis (y)" in err[0], err
    # said, it goes ahead
    assert main(["generate", "--preset", "lstm3_long_small", "--seed", str(path), "--frames", "10",
                 "--up", "y", "--out", str(out)]) == 0
