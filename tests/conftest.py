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
