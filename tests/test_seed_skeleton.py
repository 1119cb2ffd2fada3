"""A seed with the model's joint names but another hierarchy or scale is refused; other people on
the same rig pass (issue 21 #5)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import motionzoo
from motionzoo.bvh import Skeleton
from motionzoo.bvh.compare import check_seed_skeleton
from motionzoo.cli import main

ROT = ("Zrotation", "Xrotation", "Yrotation")
POS = ("Xposition", "Yposition", "Zposition") + ROT


def _rig(scale=1.0, bone_scale=None, swap=False) -> Skeleton:
    names = ["Hips", "Spine", "Chest", "Neck", "LeftUpLeg", "LeftLeg"]
    parents = [-1, 0, 1, 2, 0, 4]
    offsets = np.array([[0, 90, 0], [0, 10, 0], [0, 15, 0], [0, 20, 0], [10, -5, 0], [0, -40, 0]], float)
    offsets = offsets * scale
    if bone_scale:
        offsets[5] *= bone_scale
    if swap:   # Chest above Spine
        names[1], names[2] = names[2], names[1]
    return Skeleton(names, parents, offsets, [POS] + [ROT] * 5)


def test_the_same_rig_and_a_uniformly_larger_body_pass():
    assert check_seed_skeleton(_rig(), _rig(), "s").tolist() == [1.0] * 5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(check_seed_skeleton(_rig(), _rig(scale=1.15), "s"), 1.15)


def test_a_swapped_hierarchy_is_refused_naming_the_joint():
    with pytest.raises(ValueError, match=r"s: joint 'Spine' has parent 'Chest' in the seed but 'Hips' "
                                         r"in the model's skeleton: a different hierarchy"):
        check_seed_skeleton(_rig(), _rig(swap=True), "s")


@pytest.mark.parametrize("scale, factor, back", [(0.01, "0.01x", "100"), (2.54, "2.54x", "0.394")])
def test_one_factor_on_every_bone_is_refused_naming_it(scale, factor, back):
    with pytest.raises(ValueError, match=rf"every bone is {factor} the model's \(5 bones\): the seed is in "
                                         rf"other units; rescale it by {back} \(e.g. --cm-per-unit"):
        check_seed_skeleton(_rig(), _rig(scale=scale), "s")


def test_another_rig_in_other_units_is_refused_though_its_proportions_differ():
    # before: only one factor on every bone was refused; a Mixamo seed (cm) for a model of CMU's
    # units had bones 3.6-20x the model's and passed with a warning, and generated a figure a
    # tenth of the seed's size
    with pytest.raises(ValueError, match=r"s: every bone is 3-4.2x the model's \(median 3x, 5 bones\): "
                                         r"the seed is in other units than the model's data; rescale it "
                                         r"by about 0.333"):
        check_seed_skeleton(_rig(), _rig(scale=3.0, bone_scale=1.4), "s")
    with pytest.raises(ValueError, match=r"every bone is 0.3-0.42x the model's \(median 0.3x"):
        check_seed_skeleton(_rig(), _rig(scale=0.3, bone_scale=1.4), "s")
    # a body 1.6x the model's with one limb longer still: other proportions, a warning
    with pytest.warns(UserWarning, match=r"5 of 5 bones differ"):
        check_seed_skeleton(_rig(), _rig(scale=1.6, bone_scale=1.4), "s")


def test_other_proportions_warn_naming_the_worst_bone():
    with pytest.warns(UserWarning, match=r"1 of 5 bones differ .* more than 25% \(worst: 'LeftLeg', 1.40x\)"):
        check_seed_skeleton(_rig(), _rig(bone_scale=1.4), "s")


def test_translations_are_not_bones_on_bandai(bvh_dir):
    # every Bandai joint has 6 channels; Hips carries the world translation under joint_Root
    files = sorted((bvh_dir / "bandai_namco_dataset1").glob("*.bvh"))
    model = motionzoo.read_bvh(files[0]).skeleton
    for path in files[1::40]:                 # other takes, other actors: identical bones
        seed = motionzoo.read_bvh(path)
        ratios = check_seed_skeleton(model, seed.skeleton, path.name, seed_positions=seed.positions())
        assert len(ratios) == model.n_joints - 2   # no root, no joint_Root -> Hips translation
        np.testing.assert_allclose(ratios, 1.0, atol=1e-9)


def _metre_take(bvh_dir, tmp_path):
    """The preset's own seed clip with every OFFSET and translation in metres."""
    from motionzoo.presets import preset_seed

    lines = preset_seed("lstm3_long_small").read_text().splitlines()
    out, in_motion = [], False
    for line in lines:
        words = line.split()
        if words and words[0] == "OFFSET":
            metres = " ".join(f"{float(w) / 100:.6f}" for w in words[1:])
            line = line[:line.index("OFFSET")] + "OFFSET " + metres
        elif in_motion and words and words[0][0] in "-0123456789.":
            values = [float(w) for w in words]
            # Bandai: 6 channels per joint, positions first
            for j in range(0, len(values), 6):
                values[j:j + 3] = [v / 100 for v in values[j:j + 3]]
            line = " ".join(f"{v:.6f}" for v in values)
        if line.startswith("Frame Time"):
            in_motion = True
        out.append(line)
    path = tmp_path / "metres.bvh"
    path.write_text("\n".join(out) + "\n")
    return path


def test_the_cli_refuses_a_take_in_metres_for_a_centimetre_model(bvh_dir, tmp_path, capsys):
    seed = _metre_take(bvh_dir, tmp_path)
    code = main(["generate", "--preset", "lstm3_long_small", "--seed", str(seed), "--frames", "5",
                 "--out", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert code != 0 and not (tmp_path / "x.npz").exists()
    assert "every bone is 0.01x the model's" in err and "rescale it by 100" in err
