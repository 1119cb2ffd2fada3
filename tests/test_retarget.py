"""Retargeting a take of another rig onto a model's skeleton (motionzoo.data.retarget, --retarget)."""
from __future__ import annotations

import numpy as np
import pytest

import motionzoo
from motionzoo.bvh import positions_to_bvh, read_bvh, write_bvh
from motionzoo.bvh.axes import rotate_positions, rotate_skeleton, up_rotation
from motionzoo.cli import main
from motionzoo.data.retarget import RetargetError, can_retarget, retarget
from motionzoo.presets import preset_seed

PRESET = "lstm3_long_small"


@pytest.fixture(scope="module")
def model():
    return motionzoo.load(PRESET)


@pytest.fixture(scope="module")
def takes(bvh_dir):
    return {"bandai": bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh",
            "cmu": bvh_dir / "cmu_fairmotion" / "01_01.bvh",
            "cmu_biped": bvh_dir / "cmu_bvh11" / "131_03.bvh",
            "lafan1": bvh_dir / "pypi_bvhtools" / "test2.bvh",
            "mocapbank": bvh_dir / "pypi_bvhtoolbox" / "test_mocapbank.bvh"}


def _bones(positions, skeleton):
    parents = np.asarray(skeleton.parents)
    kids = np.flatnonzero(parents >= 0)
    return np.linalg.norm(positions[:, kids] - positions[:, parents[kids]], axis=-1), kids


def test_a_take_of_the_rig_itself_comes_back_as_it_was(model, takes):
    take = read_bvh(takes["bandai"])
    for reference in (None, read_bvh(preset_seed(PRESET))):
        again = retarget(take, model.conventions.skeleton, reference=reference)
        np.testing.assert_allclose(again.positions(), take.positions(), atol=1e-5)


def test_a_cmu_take_gets_the_models_bones_and_pelvis_shape_and_a_scaled_path(model, takes):
    sk = model.conventions.skeleton
    take = read_bvh(takes["cmu"])
    out = retarget(take, model, where="01_01.bvh")   # a preset: its clip shapes pelvis and chest
    assert list(out.skeleton.names) == list(sk.names) and out.frame_time == take.frame_time
    P = out.positions()
    lengths, kids = _bones(P, sk)
    clip = read_bvh(preset_seed(PRESET)).positions()
    own, _ = _bones(clip, sk)   # the rig's bones as its own take has them
    rigid = [i for i, k in enumerate(kids) if sk.names[k] != "Hips"]   # Hips: the path, under joint_Root
    np.testing.assert_allclose(lengths[:, rigid], np.broadcast_to(np.median(own[:, rigid], axis=0),
                                                                  (len(P), len(rigid))), atol=1e-4)
    # the pelvis and shoulders as the Bandai-Namco clip has them: hip width 12.9 cm (CMU's own
    # joints, by direction alone, give 7.5 and the preset then crouched at 41 cm)
    names = list(sk.names)
    width = np.linalg.norm(P[:, names.index("UpperLeg_L")] - P[:, names.index("UpperLeg_R")], axis=1)
    want = np.linalg.norm(clip[:, names.index("UpperLeg_L")] - clip[:, names.index("UpperLeg_R")], axis=1)
    np.testing.assert_allclose(width, want.mean(), rtol=1e-3)
    plain = retarget(take, sk, reference=False).positions()   # the take's rig's girdles
    assert np.linalg.norm(plain[0, names.index("UpperLeg_L")] - plain[0, names.index("UpperLeg_R")]) < 9
    # a bare skeleton (a model fitted in Python has no clip): its rest pose has the same girdles
    np.testing.assert_allclose(retarget(take, sk).positions(), P, atol=1e-4)
    # the path: CMU's hips, scaled by the ratio of the legs (units included), the ground kept
    src = take.positions()
    travel = np.linalg.norm(P[-1, 1, [0, 2]] - P[0, 1, [0, 2]])
    ratio = travel / np.linalg.norm(src[-1, 0, [0, 2]] - src[0, 0, [0, 2]])
    assert 4.0 < ratio < 6.0   # CMU's units are about 5.6 cm
    ankles = P[:, [names.index("Foot_L"), names.index("Foot_R")], 1]
    assert 8.0 < ankles.min() < 16.0   # Bandai-Namco's own ankles: 11.7 cm at their lowest


def test_a_z_up_take_is_turned_first(model, takes):
    take = read_bvh(takes["cmu"])[:240]
    R = up_rotation("y", "z")
    zup = positions_to_bvh(rotate_positions(take.positions(), R), rotate_skeleton(take.skeleton, R),
                           frame_time=take.frame_time)
    np.testing.assert_allclose(retarget(zup, model).positions(), retarget(take, model).positions(),
                               atol=1e-3)


@pytest.mark.parametrize("which", ["cmu", "cmu_biped", "lafan1"])
def test_the_preset_continues_a_retargeted_take_upright(model, takes, which):
    # the README's two lines, through the public name
    seed = motionzoo.retarget(motionzoo.read_bvh(str(takes[which])), model)
    generated = motionzoo.generate(model, seed, 200).positions()
    hips = generated[:, list(model.conventions.skeleton.names).index("Hips"), 1]
    # Bandai-Namco's hips walk at 88-93 cm; a crouch (the girdles by direction alone) is 38-42
    assert 80 < np.median(hips) < 100 and hips.min() > 70, (np.median(hips), hips.min())


def test_retarget_is_public_and_takes_a_path(model, takes):
    assert motionzoo.retarget is retarget and "retarget" in motionzoo.__all__
    np.testing.assert_array_equal(motionzoo.retarget(str(takes["cmu"]), model).positions(),
                                  retarget(read_bvh(takes["cmu"]), model).positions())
    with pytest.warns(UserWarning, match=f"^retarget: {takes['mocapbank']} has no counterpart for Toes_L"):
        retarget(takes["mocapbank"], model)   # a Path: named in messages


def _without(take, name: str):
    """The take with one joint dropped (its children hung from its parent): a rig that lacks it."""
    keep = [n for n in take.skeleton.names if n != name]
    skeleton = take.skeleton.subset(keep)
    return positions_to_bvh(take.positions()[:, [take.skeleton.names.index(n) for n in skeleton.names]],
                            skeleton, frame_time=take.frame_time, reference=False)


def test_rigs_that_do_not_cover_the_models_are_refused(model, takes):
    chestless = _without(read_bvh(takes["bandai"])[:30], "Chest")   # neck and arms then hang from Spine
    sk = model.conventions.skeleton
    assert not can_retarget(chestless.skeleton.names, sk)
    assert can_retarget(read_bvh(takes["cmu"]).skeleton.names, sk)
    assert can_retarget(read_bvh(takes["mocapbank"]).skeleton.names, sk)   # toes: kept at rest angle
    with pytest.raises(RetargetError, match=r"^retarget: nc.bvh has no counterpart for 1 joint\(s\) of the "
                                            r"skeleton \(Chest\)"):
        retarget(chestless, model, where="nc.bvh")
    with pytest.raises(RetargetError, match="reference= must be a take on the skeleton"):
        retarget(read_bvh(takes["cmu"]), model, reference=chestless)


def test_a_take_without_toes_gets_them_as_the_rigs_own_takes_hold_them(model, takes):
    sk = model.conventions.skeleton
    names = list(sk.names)
    said = (r"^retarget: mb.bvh has no counterpart for Toes_L, Toes_R: placed at the angle to their "
            r"parent's bone that the rig's reference take holds them at")
    with pytest.warns(UserWarning, match=said):
        P = retarget(read_bvh(takes["mocapbank"]), model, where="mb.bvh").positions()
    clip = read_bvh(preset_seed(PRESET)).positions()

    def toes_ahead(P):   # the toes' direction from the ankle along the figure's heading
        lat = P[:, names.index("UpperLeg_L")] - P[:, names.index("UpperLeg_R")]
        ahead = np.cross(lat, [0.0, 1.0, 0.0])
        ahead /= np.linalg.norm(ahead, axis=1, keepdims=True)
        toe = P[:, names.index("Toes_L")] - P[:, names.index("Foot_L")]
        return np.sum(toe * ahead, axis=1) / np.linalg.norm(toe, axis=1)

    own, kids = _bones(clip, sk)
    lengths, _ = _bones(P, sk)
    toes = [i for i, k in enumerate(kids) if sk.names[k] in ("Toes_L", "Toes_R")]
    np.testing.assert_allclose(lengths[:, toes], np.median(own[:, toes], axis=0)[None].repeat(len(P), 0),
                               rtol=1e-5)
    # ahead, as in the rig's own walk (median 0.76 there), not down the shin (the rest OFFSETs)
    assert np.median(toes_ahead(P)) > 0.4 and np.median(toes_ahead(clip)) > 0.6
    generated = motionzoo.generate(model, retarget(read_bvh(takes["mocapbank"]), model), 200).positions()
    assert 80 < np.median(generated[:, names.index("Hips"), 1]) < 100


def test_a_take_onto_a_cmu_skeleton_places_the_joints_its_rig_lacks(takes):
    cmu = read_bvh(takes["cmu"])
    sk, names = cmu.skeleton, list(cmu.skeleton.names)
    take = read_bvh(takes["bandai"])
    with pytest.warns(UserWarning, match="no counterpart for LeftFingerBase, LFingers, LThumb"):
        P = retarget(take, sk, reference=cmu).positions()
    rest_lengths = sk.bone_lengths()
    lengths, kids = _bones(P, sk)
    np.testing.assert_allclose(lengths, np.broadcast_to(rest_lengths[kids], lengths.shape), atol=1e-9)
    # CMU's LHipJoint / LowerBack / LowerNeck sit where their OFFSET puts them: on their parent
    for extra, parent in (("LHipJoint", "Hips"), ("LowerBack", "Hips"), ("Neck", "Spine1")):
        np.testing.assert_allclose(P[:, names.index(extra)], P[:, names.index(parent)], atol=1e-9)
    # the pelvis as the CMU reference has it (by the take's alone: Bandai-Namco's wider hips)
    def width(P):
        return np.linalg.norm(P[:, names.index("LeftUpLeg")] - P[:, names.index("RightUpLeg")], axis=1)
    own = np.median(width(cmu.positions()))
    np.testing.assert_allclose(width(P), own, rtol=0.01)
    assert np.median(width(retarget(take, sk, reference=False).positions())) > 1.5 * own
    np.testing.assert_allclose(width(retarget(take, sk).positions()), own, rtol=0.02)   # CMU's rest pose
    # the path: Bandai-Namco's hips scaled by the legs (centimetres to CMU's units)
    src = take.positions()[:, list(take.skeleton.names).index("Hips")]
    ratio = P[:, 0] / src
    np.testing.assert_allclose(ratio, ratio.flat[0], rtol=1e-9)
    assert 0.15 < ratio.flat[0] < 0.22


def test_cli_retarget_continues_a_cmu_seed_with_the_preset(takes, tmp_path, capsys):
    out = tmp_path / "walk.bvh"
    assert main(["generate", "--preset", PRESET, "--seed", str(takes["cmu"]), "--retarget",
                 "--frames", "5", "--out", str(out)]) == 0
    written = read_bvh(out)
    assert written.skeleton.n_joints == 22 and written.n_frames == 60 + 5
    capsys.readouterr()
    # without it, the refusal says --retarget would do
    assert main(["generate", "--preset", PRESET, "--seed", str(takes["cmu"]), "--frames", "5",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "carry the seed over to the model's skeleton by bone directions (--retarget)," in err
    assert "(leave out --seed for the preset's own clip)" in err
    chestless = tmp_path / "chestless.bvh"
    write_bvh(chestless, _without(read_bvh(takes["bandai"])[:90], "Chest"))
    assert main(["generate", "--preset", PRESET, "--seed", str(chestless), "--retarget",
                 "--frames", "5", "--out", str(tmp_path / "x.bvh")]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"motionzoo generate: error: --retarget: {chestless} has no "
                          f"counterpart for 1 joint(s) of the skeleton (Chest)")


def test_a_run_shapes_other_rigs_takes_by_its_held_out_take(takes, bvh_dir, tmp_path):
    from motionzoo.runs import held_out_seed

    run = tmp_path / "run"
    folder = bvh_dir / "bandai_namco_dataset1"
    files = [str(folder / f"dataset-1_walk_{s}_001.bvh") for s in ("normal", "happy", "old")]
    assert main(["train", "lstm1_small", "--data", *files, "--split-by", "file", "--out", str(run),
                 "--epochs", "1", "--quality-seeds", "0", "--verbose", "0", "units=8", "window=30",
                 "step=15"]) == 0
    model = motionzoo.load(run)
    assert model.reference_clip == held_out_seed(run)[0] and str(model.reference_clip) in files
    names = list(model.conventions.skeleton.names)
    cmu = retarget(read_bvh(takes["cmu"])[:480], model).positions()
    own = read_bvh(model.reference_clip).positions()

    def width(P):   # the hip joints as the run's own held-out take places them
        return np.linalg.norm(P[:, names.index("UpperLeg_L")] - P[:, names.index("UpperLeg_R")], axis=1)

    np.testing.assert_allclose(width(cmu), np.median(width(own)), rtol=1e-3)


def test_the_least_turn_takes_each_direction_onto_the_other():
    from motionzoo.bvh.ik import _min_rotation as _align  # what retarget turns chains by

    rng = np.random.default_rng(0)
    a = rng.normal(size=(200, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = rng.normal(size=(200, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[:3] = -a[:3]   # opposite: a half turn
    b[3] = a[3]      # the same: none
    R = _align(a, b)
    np.testing.assert_allclose(np.einsum("fij,fj->fi", R, a), b, atol=1e-12)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R[3], np.eye(3), atol=1e-12)


def test_every_rig_onto_every_rig(bvh_dir):
    """All the rigs beside the project, each carried onto each (by the target's own take as the
    reference): every frame finite, the target's joints, and every bone that is rigid in the
    target's own take one length throughout."""
    import warnings

    from conftest import REAL_FAMILIES

    takes = [read_bvh(bvh_dir / rel)[:40] for rel, _ in REAL_FAMILIES]
    for source in takes:
        for target in takes:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)   # the joints a rig lacks, named
                out = retarget(source, target.skeleton, reference=target)
            P = out.positions()
            assert list(out.skeleton.names) == list(target.skeleton.names) and np.isfinite(P).all()
            lengths, _ = _bones(P, target.skeleton)
            own, _ = _bones(target.positions(), target.skeleton)
            height = np.ptp(P[0], axis=0).max()
            rigid = np.ptp(own, axis=0) < 1e-5 * height   # not Bandai-Namco's Hips: the path, from joint_Root
            assert rigid.sum() >= len(rigid) - 1
            assert np.ptp(lengths[:, rigid], axis=0).max() < 1e-5 * height


def test_a_model_built_in_python_shapes_by_its_rigs_rest_pose(takes, bvh_dir):
    folder = bvh_dir / "bandai_namco_dataset1"
    files = [str(folder / f"dataset-1_walk_{s}_001.bvh") for s in ("normal", "happy", "old", "proud")]
    train, _, _ = motionzoo.runs.make_splits(motionzoo.model_config("lstm1_small"), files)
    model = motionzoo.build("lstm1_small", dataset=train, units=8)
    assert getattr(model, "reference_clip", None) is None   # no clip: the skeleton's rest pose
    names = list(model.conventions.skeleton.names)

    def width(P):
        return np.linalg.norm(P[:, names.index("UpperLeg_L")] - P[:, names.index("UpperLeg_R")], axis=1)

    clip = read_bvh(preset_seed(PRESET)).positions()
    P = retarget(read_bvh(takes["cmu"])[:240], model).positions()
    np.testing.assert_allclose(width(P), np.median(width(clip)), rtol=1e-3)   # not CMU's 7.5 cm


def test_an_unreal_mannequin_take_goes_both_ways(model, takes, tmp_path):
    import warnings

    from conftest import unreal4_skeleton

    ue4 = unreal4_skeleton()
    take = read_bvh(takes["bandai"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # fingers and twist bones Bandai-Namco lacks
        ue = retarget(take, ue4)
    path = tmp_path / "ue4.bvh"
    write_bvh(path, ue)
    ue = read_bvh(path)
    P, names = ue.positions(), list(ue4.names)
    # the root carries the path (the pelvis has no position channels): on the ground, under the pelvis
    root, pelvis = P[:, names.index("root")], P[:, names.index("pelvis")]
    np.testing.assert_allclose(pelvis - root, np.broadcast_to([0, 96, 0], root.shape), atol=1e-4)
    assert np.ptp(root[:, 2]) > 100
    # a twist bone on its limb's bone, where its OFFSET puts it
    for twist, a, b, at in (("upperarm_twist_01_l", "upperarm_l", "lowerarm_l", 7 / 28),
                            ("calf_twist_01_l", "calf_l", "foot_l", 20 / 42)):
        np.testing.assert_allclose(P[:, names.index(twist)],
                                   P[:, names.index(a)] + at * (P[:, names.index(b)] - P[:, names.index(a)]),
                                   atol=1e-4)
    # back onto Bandai-Namco's rig: the take it came from
    np.testing.assert_allclose(retarget(ue, take.skeleton).positions(), take.positions(), atol=1e-3)
    # the preset continues it, retargeted or as a seed whose names the Unreal map gives it
    hips = list(model.conventions.skeleton.names).index("Hips")
    for seed in (motionzoo.retarget(str(path), model), str(path)):
        generated = motionzoo.generate(model, seed, 120).positions()
        assert 80 < np.median(generated[:, hips, 1]) < 100
