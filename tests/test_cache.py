"""The position cache: an entry's checksum covers its metadata as well as its positions."""
from __future__ import annotations

import json

import numpy as np
import pytest

from motionzoo.bvh import Skeleton
from motionzoo.data.cache import PositionCache


def _skeleton() -> Skeleton:
    return Skeleton(["Hips", "Spine", "Head"], [-1, 0, 1], [[0, 0, 0], [0, 10, 0], [0, 5, 0]],
                    [["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"],
                     ["Zrotation", "Xrotation", "Yrotation"], ["Zrotation", "Xrotation", "Yrotation"]])


def _rewrite_meta(path, change) -> None:
    """Change the entry's metadata in place and keep its stored checksum, as a tamperer would."""
    with np.load(path, allow_pickle=False) as z:
        positions = z["positions"]
        meta = json.loads(bytes(z["meta"]).decode())
    change(meta)
    np.savez(path, positions=positions, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))


@pytest.mark.parametrize("change", [
    lambda m: m.update(frame_time=0.5),                               # a plausible wrong rate
    lambda m: m["skeleton"]["names"].__setitem__(1, "Chest"),         # a renamed joint
    lambda m: m["skeleton"]["parents"].__setitem__(2, 0),             # a changed parent
], ids=["frame_time", "renamed_joint", "changed_parent"])
def test_metadata_changed_under_a_valid_positions_checksum_is_rebuilt(tmp_path, change):
    cache = PositionCache(tmp_path)
    positions = np.random.default_rng(0).normal(size=(4, 3, 3)).astype(np.float32)
    config = _skeleton().get_config()
    path = cache.store("k", positions, config, 1 / 30)
    entry = cache.load("k")
    assert entry is not None and entry["frame_time"] == 1 / 30
    np.testing.assert_array_equal(entry["positions"], positions)
    assert entry["skeleton"] == json.loads(json.dumps(config))

    _rewrite_meta(path, change)
    assert cache.load("k") is None          # refused ...
    assert not path.exists()                # ... and removed, so the caller re-reads the BVH file
