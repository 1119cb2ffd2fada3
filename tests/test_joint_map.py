"""Joint-name maps: built-in families onto one canonical set, user maps, bad map files."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from motionzoo.bvh import read_bvh
from motionzoo.bvh.skeleton import Skeleton
from motionzoo.data import MotionSequence, split
from motionzoo.data.joint_map import (
    JointMapError,
    builtin_joint_maps,
    canonical_joint_names,
    map_onto,
    map_to,
    resolve_joint_map,
)
from motionzoo.data.sources import load_source

LIMBS = [f"{side}{part}" for side in ("Left", "Right")
         for part in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase")]
MERGED = ["Hips", "Spine1", "Spine2", "Neck", "Head",
          "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
          "RightShoulder", "RightArm", "RightForeArm", "RightHand",
          "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase",
          "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]


@pytest.fixture(scope="module")
def family_files(bvh_dir):
    """One file of every naming family in the shared data (named: the folder may grow)."""
    return {
        "bandai_namco": bvh_dir / "bandai_namco_dataset1" / "dataset-1_walk_normal_001.bvh",
        "cmu_biped": bvh_dir / "cmu_bvh11" / "131_01.bvh",
        "cmu_motionbuilder": bvh_dir / "cmu_fairmotion" / "01_01.bvh",
        "xia": bvh_dir / "xia_deep_motion_editing" / "angry_13_000.bvh",
        "lafan1": bvh_dir / "pypi_bvhtools" / "test2.bvh",
        "mixamo": bvh_dir / "pypi_bvhtoolbox" / "test_freebvh.bvh",
        "mocapbank": bvh_dir / "pypi_bvhtoolbox" / "test_mocapbank.bvh",
    }


def test_every_builtin_target_is_canonical_and_every_family_is_recognised(family_files):
    canonical = set(canonical_joint_names())
    assert builtin_joint_maps() == ["auto", "mixamo", "bandai_namco", "cmu", "lafan1", "unreal"]
    auto = resolve_joint_map("auto")
    expected = {"bandai_namco": "bandai_namco", "cmu_biped": "cmu_biped",
                "cmu_motionbuilder": "cmu_motionbuilder", "xia": "cmu_motionbuilder",
                "lafan1": "lafan1", "mixamo": "mixamo", "mocapbank": "cmu_biped"}
    for family, path in family_files.items():
        names = read_bvh(path).skeleton.names
        new, variant = auto.rename(names, str(path))
        assert variant == expected[family], family
        assert set(new) <= canonical, (family, sorted(set(new) - canonical))
        wanted = set(LIMBS) if family != "mocapbank" else set(LIMBS) - {"LeftToeBase", "RightToeBase"}
        assert wanted <= set(new), (family, sorted(wanted - set(new)))
        assert {"Hips", "Spine2", "Neck", "Head"} <= set(new)


def test_mixed_bandai_cmu_xia_directory_merges_with_both_arms_and_legs(family_files, tmp_path):
    folder = tmp_path / "mixed"
    folder.mkdir()
    for key in ("bandai_namco", "cmu_biped", "xia"):
        (folder / family_files[key].name).symlink_to(family_files[key])
    # without a map, the names they share by chance are 3 joints: refused, naming the fix
    with pytest.raises(ValueError, match=r"keep only 3 of the 31 joints .*\(Hips, Neck, Head\)") as err:
        MotionSequence(folder, window=60, joints="shared", cache_dir=tmp_path)
    assert "joint_map='auto'" in str(err.value)
    with pytest.warns(UserWarning, match="keeps the 21 joints all 3 files share") as rec:
        ds = MotionSequence(folder, window=60, step=60, shuffle=False, normalize=False,
                            joints="shared", joint_map="auto", cache_dir=tmp_path)
    assert ds.fps == pytest.approx(120.0, rel=1e-4)   # the first file's: 131_01.bvh sorts first
    assert sorted(ds.joint_names) == sorted(MERGED) and ds.joint_names[:3] == ["Hips", "LeftUpLeg", "LeftLeg"]
    message = str(rec[0].message)
    assert "dataset-1_walk_normal_001.bvh: Root (1 of 22)" in message
    assert "LeftHipJoint, RightHipJoint, LowerBack, LowerNeck" in message
    parent = {n: (ds.joint_names[p] if p >= 0 else None) for n, p in zip(ds.joint_names, ds.parents)}
    assert parent["Hips"] is None and parent["Spine1"] == "Hips" and parent["Head"] == "Neck"
    assert parent["LeftShoulder"] == parent["RightShoulder"] == "Spine2"
    assert parent["LeftArm"] == "LeftShoulder" and parent["LeftUpLeg"] == "Hips"
    assert parent["RightToeBase"] == "RightFoot"
    # each file's columns are its own joints under their new names
    store, k = ds._store, ds.joint_names.index("LeftArm")
    for key, old in (("bandai_namco", "UpperArm_L"), ("cmu_biped", "LeftShoulder"), ("xia", "LeftArm")):
        motion = read_bvh(family_files[key])
        column = store.arrays[store.names.index(str(folder / family_files[key].name))][:, 3 * k:3 * k + 3]
        pos = motion.positions()[:, motion.skeleton.names.index(old)].astype(np.float32)
        if key == "bandai_namco":     # 30 fps, resampled to 120: the first frame is the file's
            np.testing.assert_allclose(column[0], pos[0], rtol=1e-6)
            assert len(column) == 4 * (len(pos) - 1) + 1
        else:
            np.testing.assert_array_equal(column, pos)


def test_cmu_map_makes_both_naming_variants_one_31_joint_skeleton(family_files, tmp_path):
    files = [family_files["cmu_biped"], family_files["cmu_motionbuilder"], family_files["xia"]]
    with pytest.raises(ValueError, match="do not share the skeleton"):
        load_source(files, window=100, cache_dir=tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")    # nothing dropped, nothing unrecognised: no warning
        store = load_source(files, window=100, joint_map="cmu", cache_dir=tmp_path)
    assert len(store.joint_names) == 31 and store.joint_names[2] == "LeftUpLeg"
    k = store.joint_names.index("LeftArm")
    biped = read_bvh(files[0])
    j = biped.skeleton.names.index("LeftShoulder")     # the upper arm in 3ds-Max naming
    np.testing.assert_array_equal(store.arrays[0][:, 3 * k:3 * k + 3],
                                  biped.positions()[:, j].astype(np.float32))
    assert store.skeleton.names == store.joint_names


def test_mixamo_prefix_is_stripped(family_files, tmp_path):
    store = load_source(family_files["mixamo"], window=10, joint_map="mixamo", cache_dir=tmp_path)
    assert store.joint_names[:6] == ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"]
    assert not any(":" in n for n in store.joint_names) and len(store.joint_names) == 55


def test_a_map_that_recognises_no_joint_warns_naming_the_file(family_files, tmp_path):
    with pytest.warns(UserWarning, match="joint map bandai_namco recognises none of the joint names of "
                                         "1 file") as rec:
        store = load_source(family_files["cmu_biped"], window=10, joint_map="bandai_namco",
                            cache_dir=tmp_path)
    assert "131_01.bvh" in str(rec[0].message)
    assert store.joint_names == read_bvh(family_files["cmu_biped"]).skeleton.names


def test_user_maps_from_a_dict_and_a_yaml_file(tmp_path):
    sk = Skeleton(["pelvis", "thigh", "shin"], [-1, 0, 1], [[0, 0, 0], [0, -1, 0], [0, -40, 0]],
                  [("Xrotation",)] * 3)
    pos = np.arange(2 * 61 * 9, dtype=np.float32).reshape(2, 61, 9)
    store = load_source(list(pos), window=10, skeleton=sk, joint_map={"pelvis": "Hips", "thigh": "LeftUpLeg"})
    assert store.joint_names == ["Hips", "LeftUpLeg", "shin"]
    np.testing.assert_array_equal(store.arrays[1], pos[1])
    path = tmp_path / "map.yaml"
    path.write_text("# mine\npelvis: Hips\nshin: LeftLeg\n")
    ds = MotionSequence(list(pos), window=10, skeleton=sk, joint_map=str(path), joints=["Hips", "LeftLeg"],
                        normalize=False, shuffle=False)
    assert ds.joint_names == ["Hips", "LeftLeg"]
    np.testing.assert_array_equal(ds._store.arrays[0], pos[0][:, [0, 1, 2, 6, 7, 8]])
    train, _, _ = split(list(pos), val=0.2, test=0, window=10, step=10, skeleton=sk, joint_map=str(path))
    assert train.joint_names == ["Hips", "thigh", "LeftLeg"]
    with pytest.raises(JointMapError, match=r"rig.bvh: joint map joint_map gives joints 'pelvis' and "
                                            r"'shin' the same name 'Hips'"):
        resolve_joint_map({"pelvis": "Hips", "shin": "Hips"}).rename(sk.names, "rig.bvh")


@pytest.mark.parametrize("text, expected", [
    ("pelvis: Hips\nthigh:\n", r"map.yaml: key 'thigh': expected the new joint name \(a non-empty "
                               r"string\), found nothing"),
    ("pelvis: Hips\n3: LeftLeg\n",
     r"map.yaml: key 3: expected a joint name \(a non-empty string\), found int 3"),
    ("pelvis: [Hips]\n", r"map.yaml: key 'pelvis': expected the new joint name .*found list \['Hips'\]"),
    ("- pelvis\n- Hips\n", r"map.yaml: expected a mapping of joint names \(old name: new name\), found list"),
    ("pelvis: Hips\n  thigh: x: y\n", r"map.yaml: line 2, column \d+: "),
    ("", r"map.yaml: the file is empty"),
    ("{}", r"map.yaml: the mapping is empty"),
])
def test_bad_map_files_name_the_file_and_the_key(tmp_path, text, expected):
    path = tmp_path / "map.yaml"
    path.write_text(text)
    with pytest.raises(JointMapError, match=expected):
        resolve_joint_map(str(path))


def test_unknown_names_and_missing_files_say_what_is_accepted(tmp_path):
    with pytest.raises(JointMapError, match="unknown joint map 'cmu31': expected one of auto, mixamo, "
                                            "bandai_namco, cmu, lafan1, unreal, or a YAML file"):
        resolve_joint_map("cmu31")
    with pytest.raises(JointMapError, match=r"joint map .*nope.yaml: the file does not exist"):
        resolve_joint_map(str(tmp_path / "nope.yaml"))
    with pytest.raises(JointMapError, match="joint_map: key 'a': expected the new joint name"):
        resolve_joint_map({"a": 1})
    with pytest.raises(JointMapError, match="joint_map must be"):
        resolve_joint_map(3)


def test_files_in_different_units_warn_naming_both(family_files, tmp_path):
    # before: Bandai-Namco's centimetres beside CMU's units trained one model on both scales
    # silently, and a seed of either was far from the skeleton the model records
    files = [family_files["cmu_biped"], family_files["bandai_namco"]]
    with pytest.warns(UserWarning) as rec:
        load_source(files, window=60, joints="shared", joint_map="auto", cache_dir=tmp_path)
    found = [str(w.message) for w in rec if "differ in size" in str(w.message)]
    assert len(found) == 1
    assert found[0].startswith("the files' figures differ in size by ")
    assert f" long in all in {files[0].name}, " in found[0]
    assert f" in {files[1].name}): they are in different units" in found[0]
    ratio = float(found[0].split("differ in size by ")[1].split("x")[0])
    assert 4 < ratio < 6   # centimetres against CMU's units (about 2.54 / 0.45 = 5.6)
    # the takes of one corpus, whose actors differ in size and whose Hips carry the world
    # translation under a static joint_Root: no warning
    takes = sorted((family_files["bandai_namco"].parent).glob("*.bvh"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_source(takes, window=10, cache_dir=tmp_path)


def test_map_onto_renames_one_cmu_naming_onto_the_other_and_refuses_other_rigs(family_files):
    biped = read_bvh(family_files["cmu_biped"]).skeleton
    builder = read_bvh(family_files["cmu_motionbuilder"]).skeleton
    onto = map_onto(builder.names, biped.names)
    assert sorted(onto.values()) == sorted(biped.names) and len(onto) == 31
    # the same joint, named each way: the thigh, the upper arm and the clavicle
    assert (onto["LeftUpLeg"], onto["LeftArm"], onto["LeftShoulder"]) == ("LeftHip", "LeftShoulder",
                                                                          "LeftCollar")
    # renamed, the hierarchy is the other file's, joint for joint
    def parent(sk, name):
        p = sk.parents[sk.index(name)]
        return None if p < 0 else sk.names[p]

    assert all(onto.get(parent(builder, n)) == parent(biped, onto[n]) for n in builder.names)
    # another rig: the Bandai-Namco skeleton gives no CMU finger joints; the 19-joint one no toes
    assert map_onto(read_bvh(family_files["bandai_namco"]).skeleton.names, biped.names) is None
    assert map_onto(read_bvh(family_files["mocapbank"]).skeleton.names, biped.names) is None


#: Unreal Engine's mannequins as exporters write them: UE4's SK_Mannequin, UE5's Manny (five
#: spine and two neck joints), twist and IK bones beside the limbs
UE4 = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "clavicle_l", "upperarm_l", "lowerarm_l",
       "hand_l", "index_01_l", "thumb_01_l", "lowerarm_twist_01_l", "upperarm_twist_01_l", "clavicle_r",
       "upperarm_r", "lowerarm_r", "hand_r", "neck_01", "head", "thigh_l", "calf_l", "calf_twist_01_l",
       "foot_l", "ball_l", "thigh_twist_01_l", "thigh_r", "calf_r", "foot_r", "ball_r", "ik_foot_root"]
UE5 = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "spine_04", "spine_05", "neck_01", "neck_02",
       "head", "clavicle_l", "upperarm_l", "lowerarm_l", "hand_l", "pinky_03_l", "clavicle_r", "upperarm_r",
       "lowerarm_r", "hand_r", "thigh_l", "calf_l", "foot_l", "ball_l", "thigh_r", "calf_r", "foot_r",
       "ball_r"]


def test_unreal_mannequins_are_a_known_family():
    auto = resolve_joint_map("auto")
    new, variant = auto.rename(UE4)
    assert variant == "unreal4"
    assert new[:10] == ["Root", "Hips", "Spine", "Spine1", "Spine2", "LeftShoulder", "LeftArm", "LeftForeArm",
                        "LeftHand", "LeftHandIndex1"]
    assert set(LIMBS) | {"Hips", "Spine2", "Neck", "Head"} <= set(new)
    # twist and IK bones keep their names; everything else is canonical
    assert sorted(set(new) - set(canonical_joint_names())) == sorted(
        ["lowerarm_twist_01_l", "upperarm_twist_01_l", "calf_twist_01_l", "thigh_twist_01_l", "ik_foot_root"])
    new, variant = auto.rename(UE5)
    assert variant == "unreal5"
    assert new[:10] == ["Root", "Hips", "Spine", "spine_02", "spine_03", "Spine1", "Spine2", "LowerNeck",
                        "Neck", "Head"]
    assert resolve_joint_map("unreal").rename(UE4)[1] == "unreal4"
    # a model of Bandai-Namco's names takes a seed of UE4's (its Spine is the joint below the chest)
    bandai = ["joint_Root", "Hips", "Spine", "Chest", "Neck", "Head", "UpperLeg_L", "LowerLeg_L", "Foot_L"]
    assert map_to(UE4, bandai) == {"root": "joint_Root", "pelvis": "Hips", "spine_02": "Spine",
                                   "spine_03": "Chest", "neck_01": "Neck", "head": "Head",
                                   "thigh_l": "UpperLeg_L", "calf_l": "LowerLeg_L", "foot_l": "Foot_L"}
