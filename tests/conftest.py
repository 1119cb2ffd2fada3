"""Shared fixtures. Real BVH files live outside the repository (never copied in)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

import motionzoo  # noqa: F401  (selects the torch backend before any test imports keras)

REPO_ROOT = Path(__file__).resolve().parents[1]

# run by Blender's own interpreter (tests/test_blender.py), not importable here: --doctest-modules
# would otherwise import it to look for docstring examples
collect_ignore = ["_blender_side.py"]

# One file of each real family, named explicitly, and the links that must come out non-rigid
# (Bandai-Namco: Hips -> joint_Root carries the world translation).
REAL_FAMILIES = [
    ("bandai_namco_dataset1/dataset-1_walk_normal_001.bvh", ["Hips"]),
    ("cmu_bvh11/131_01.bvh", []),
    ("cmu_fairmotion/01_01.bvh", []),
    ("xia_deep_motion_editing/neutral_16_000.bvh", []),
    ("pypi_bvhtoolbox/test_mocapbank.bvh", []),
    ("pypi_bvhtoolbox/test_freebvh.bvh", []),
    ("pypi_bvhtools/test2.bvh", []),
]


def bvh_data_dir() -> Path:
    """Where the shared real BVH files are: $MOTIONZOO_BVH_DIR, default ../shared/data/bvh."""
    return Path(os.environ.get("MOTIONZOO_BVH_DIR", REPO_ROOT.parent / "shared" / "data" / "bvh"))


@pytest.fixture(scope="session")
def bvh_dir() -> Path:
    """The real-data directory; skips outside CI when it is absent, fails under CI."""
    path = bvh_data_dir()
    if not path.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"real BVH data not found at {path} (set MOTIONZOO_BVH_DIR)")
        pytest.skip(f"real BVH data not found at {path} (set MOTIONZOO_BVH_DIR)")
    return path


#: The styles of the six labelled Bandai-Namco takes the classifier tests train on.
WALK_BOW_STYLES = ("active", "angry", "childish")


@pytest.fixture(scope="module")
def walk_bow_files(bvh_dir) -> list[str]:
    """Six real Bandai-Namco takes: walk and bow in three styles (two contents to tell apart)."""
    folder = bvh_dir / "bandai_namco_dataset1"
    return [str(folder / f"dataset-1_{c}_{s}_001.bvh") for c in ("walk", "bow") for s in WALK_BOW_STYLES]


@pytest.fixture(scope="session")
def bvh_files(bvh_dir: Path) -> list[Path]:
    """Every real BVH file, sorted."""
    return sorted(bvh_dir.rglob("*.bvh"))


@pytest.fixture(scope="module")
def synthetic_paths(tmp_path_factory) -> list[str]:
    """Four small synthetic BVH takes (400 frames, seed 1), made once per test module."""
    return [str(p) for p in motionzoo.datasets.make_synthetic(
        tmp_path_factory.mktemp("synth"), n_files=4, n_frames=400, seed=1)]


#: Unreal Engine 4's SK_Mannequin as BVH exporters write it (centimetres, Y up): a root that
#: carries the motion (the pelvis has rotations only), twist bones beside the limbs, an IK bone
#: under the root; the mannequin's proportions, rounded
UNREAL4 = [("root", None, (0, 0, 0)), ("pelvis", "root", (0, 96, 0)), ("spine_01", "pelvis", (0, 10, 0)),
           ("spine_02", "spine_01", (0, 12, 0)), ("spine_03", "spine_02", (0, 14, 0)),
           ("clavicle_l", "spine_03", (4, 12, 0)), ("upperarm_l", "clavicle_l", (15, 0, 0)),
           ("lowerarm_l", "upperarm_l", (28, 0, 0)), ("hand_l", "lowerarm_l", (26, 0, 0)),
           ("index_01_l", "hand_l", (10, 0, 2)), ("thumb_01_l", "hand_l", (3, 0, 4)),
           ("lowerarm_twist_01_l", "lowerarm_l", (13, 0, 0)),
           ("upperarm_twist_01_l", "upperarm_l", (7, 0, 0)),
           ("clavicle_r", "spine_03", (-4, 12, 0)), ("upperarm_r", "clavicle_r", (-15, 0, 0)),
           ("lowerarm_r", "upperarm_r", (-28, 0, 0)), ("hand_r", "lowerarm_r", (-26, 0, 0)),
           ("neck_01", "spine_03", (0, 16, 0)), ("head", "neck_01", (0, 9, 0)),
           ("thigh_l", "pelvis", (9, -4, 0)), ("calf_l", "thigh_l", (0, -43, 0)),
           ("calf_twist_01_l", "calf_l", (0, -20, 0)), ("foot_l", "calf_l", (0, -42, 0)),
           ("ball_l", "foot_l", (0, -6, 14)), ("thigh_twist_01_l", "thigh_l", (0, -20, 0)),
           ("thigh_r", "pelvis", (-9, -4, 0)), ("calf_r", "thigh_r", (0, -43, 0)),
           ("foot_r", "calf_r", (0, -42, 0)), ("ball_r", "foot_r", (0, -6, 14)),
           ("ik_foot_root", "root", (0, 0, 0))]


def unreal4_skeleton():
    """The :data:`UNREAL4` skeleton (a ``motionzoo.bvh.Skeleton``)."""
    import numpy as np

    from motionzoo.bvh.skeleton import Skeleton

    names = [n for n, _, _ in UNREAL4]
    rotations = ("Zrotation", "Xrotation", "Yrotation")
    channels = [("Xposition", "Yposition", "Zposition", *rotations)] + [rotations] * (len(names) - 1)
    return Skeleton(names, [names.index(p) if p else -1 for _, p, _ in UNREAL4],
                    np.array([o for _, _, o in UNREAL4], dtype=float), channels)
