"""save_generated: the format by extension, ValueError for what it cannot write."""
from __future__ import annotations

import numpy as np
import pytest

from motionzoo.bvh import Skeleton, read_bvh
from motionzoo.export import save_generated
from motionzoo.synthesis import load_npz


def _skeleton() -> Skeleton:
    return Skeleton(["hips", "spine"], np.array([-1, 0]), np.array([[0.0, 0, 0], [0, 10, 0]]),
                    [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
                     ("Zrotation", "Xrotation", "Yrotation")])


def _positions(n: int = 6) -> np.ndarray:
    frames = np.zeros((n, 2, 3))
    frames[:, 0, 0] = np.arange(n)           # the root walks along x
    frames[:, 1] = frames[:, 0] + [0, 10, 0]  # the spine stays 10 above it
    return frames.reshape(n, 6)


def test_npz_keeps_positions_names_parents_and_the_unit(tmp_path):
    path = save_generated(tmp_path / "g.npz", _positions(), fps=30, skeleton=_skeleton(),
                          seed_frames=2, cm_per_unit=2.54)
    got = load_npz(path)
    np.testing.assert_array_equal(got["positions"], _positions().reshape(6, 2, 3))
    assert got["joint_names"] == ["hips", "spine"] and got["parents"].tolist() == [-1, 0]
    assert got["seed_frames"] == 2 and got["fps"] == 30.0
    assert got["cm_per_unit"] == 2.54     # the CLI passed it before, and it was dropped


def test_bvh_fits_the_skeleton(tmp_path):
    path = save_generated(tmp_path / "g.BVH", _positions(), fps=30, skeleton=_skeleton())
    motion = read_bvh(path)
    assert motion.n_frames == 6 and motion.fps == pytest.approx(30)
    np.testing.assert_allclose(motion.positions().reshape(6, 6), _positions(), atol=1e-4)


def test_gif_is_written(tmp_path):
    path = save_generated(tmp_path / "g.gif", _positions(), fps=60, skeleton=_skeleton(),
                          seed_frames=2)
    assert path.read_bytes()[:6] == b"GIF89a"


@pytest.mark.parametrize("name, skeleton, message", [
    ("g.txt", True, r"g.txt: expected a .bvh, .gif, .mp4 or .npz file, found '.txt'"),
    ("g", True, r"expected a .bvh, .gif, .mp4 or .npz file, found 'no extension'"),
    ("g.bvh", False, r"no skeleton \(trained on arrays\); write .npz or .gif instead"),
    ("g.gif", False, r"no skeleton; write .npz instead"),
])
def test_what_cannot_be_written_is_a_value_error(tmp_path, name, skeleton, message):
    with pytest.raises(ValueError, match=message):
        save_generated(tmp_path / name, _positions(), fps=30,
                       skeleton=_skeleton() if skeleton else None)
    assert not (tmp_path / name).exists()
