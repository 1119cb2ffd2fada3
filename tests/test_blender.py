"""Blender, the real client: every BVH motionzoo writes imports with the joints where motionzoo has
them, and what Blender exports reads back.

Runs Blender as a Python module (the ``bpy`` wheel, about 1 GB, in its own virtualenv) in a
subprocess: ``tests/_blender_side.py`` imports each file with the settings the README gives,
reports every posed bone head as JSON, and exports the armature again. The test is skipped
unless that interpreter exists: ``$MOTIONZOO_BPY_PYTHON``, else ``/work/bpy-venv/bin/python``
(under CI only with the variable set). Set it up once (see CONTRIBUTING.md)::

    python -m venv /work/bpy-venv && /work/bpy-venv/bin/pip install "bpy==4.5.*"
    MOTIONZOO_BPY_PYTHON=/work/bpy-venv/bin/python python -m pytest -q tests/test_blender.py -s

With ``-s`` it prints, per file, the largest distance between Blender's joints and motionzoo's
(as a share of the figure's height), the same for Blender's export read back, and the root's
largest rotation.
"""
from __future__ import annotations

import json
import os
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import REAL_FAMILIES
from motionzoo.bvh import Motion, read_bvh, write_bvh
from motionzoo.bvh.axes import detect_up_axis, rotate_positions, rotate_skeleton, up_rotation
from motionzoo.bvh.ik import positions_to_bvh

HERE = Path(__file__).resolve().parent
FRAMES = 60           # per file: Blender keys every frame of every bone
TOLERANCE = 1e-5      # of the figure's height, for what Blender shows of a file we wrote
EXPORT_TOLERANCE = 5e-5   # for Blender's own export (float32 poses written with 6 decimals)


def _bpy_python() -> Path:
    given = os.environ.get("MOTIONZOO_BPY_PYTHON")
    if given:
        path = Path(given)
        if not path.is_file():
            pytest.fail(f"MOTIONZOO_BPY_PYTHON={given}: no such interpreter")
        return path
    if os.environ.get("CI"):
        pytest.skip("Blender (bpy) tests run under CI only with MOTIONZOO_BPY_PYTHON set")
    path = Path("/work/bpy-venv/bin/python")
    if not path.is_file():
        pytest.skip("no bpy interpreter: set MOTIONZOO_BPY_PYTHON (see CONTRIBUTING.md)")
    return path


def _height(pos: np.ndarray, up: str) -> float:
    return float(np.ptp(pos[0, :, "xyz".index(up)]))


def _files(bvh_dir: Path, tmp: Path) -> list[dict]:
    """Every kind of BVH motionzoo writes, with the axis each stands along."""
    import motionzoo
    from motionzoo.cli import main
    from motionzoo.presets import preset_seed

    items = []
    for rel, _ in REAL_FAMILIES:
        motion = read_bvh(bvh_dir / rel)
        motion = Motion(motion.skeleton, motion.channels[:FRAMES], motion.frame_time)
        stem = f"{Path(rel).parent.name}_{Path(rel).stem}"
        rt = tmp / f"roundtrip_{stem}.bvh"
        positions_to_bvh(motion.positions(), motion, rt)                    # round trip
        ik = tmp / f"ik_{stem}.bvh"
        positions_to_bvh(motion.positions(), motion.skeleton, ik, frame_time=motion.frame_time,
                         reference=False)                                    # IK, no reference
        items += [{"kind": "round trip", "family": stem, "path": str(rt), "up": "y", "source": rel},
                  {"kind": "IK", "family": stem, "path": str(ik), "up": "y", "source": rel}]
    model = motionzoo.load("lstm3_long_small")
    gen = tmp / "generated.bvh"
    write_bvh(gen, motionzoo.generate(model, preset_seed("lstm3_long_small"), FRAMES, include_seed=True))
    cli = tmp / "generated_cli.bvh"
    assert main(["generate", "--preset", "lstm3_long_small", "--frames", str(FRAMES), "--out", str(cli)]) == 0
    drawn = tmp / "generated_gauss_sampled.bvh"   # the Gaussian-head preset, drawn frame by frame
    assert main(["generate", "--preset", "lstm3_long_small_gauss", "--sample", "--random-state", "0",
                 "--frames", str(FRAMES), "--out", str(drawn)]) == 0
    # a CMU take carried onto the preset's rig (--retarget), continued
    retargeted = tmp / "generated_retargeted.bvh"
    cmu = str(bvh_dir / "cmu_fairmotion/01_01.bvh")
    assert main(["generate", "--preset", "lstm3_long_small", "--seed", cmu,
                 "--retarget", "--frames", str(FRAMES), "--out", str(retargeted)]) == 0
    # a Bandai-Namco take carried onto Unreal's mannequin (the root carries the path)
    from conftest import unreal4_skeleton
    from motionzoo.data.retarget import retarget

    ue4 = tmp / "retargeted_unreal4.bvh"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # fingers and twist bones it lacks
        write_bvh(ue4, retarget(read_bvh(bvh_dir / REAL_FAMILIES[0][0])[:FRAMES], unreal4_skeleton()))
    # a Z-up seed (as Blender exports one): continued and written back Z-up
    take = read_bvh(bvh_dir / REAL_FAMILIES[0][0])
    R = up_rotation("y", "z")
    zseed = tmp / "seed_zup.bvh"
    positions_to_bvh(rotate_positions(take.positions(), R), rotate_skeleton(take.skeleton, R), zseed,
                     frame_time=take.frame_time, reference=False)
    zgen = tmp / "generated_zup.bvh"
    write_bvh(zgen, motionzoo.generate(model, zseed, FRAMES, include_seed=True))
    items += [{"kind": "generated", "family": "bandai (preset)", "path": str(gen), "up": "y"},
              {"kind": "generated (CLI)", "family": "bandai (preset)", "path": str(cli), "up": "y"},
              {"kind": "generated, sampled (CLI)", "family": "bandai (gauss preset)", "path": str(drawn),
               "up": "y"},
              {"kind": "generated, Z-up seed", "family": "bandai (preset)", "path": str(zgen), "up": "z"},
              {"kind": "generated, retargeted CMU seed (CLI)", "family": "bandai (preset)",
               "path": str(retargeted), "up": "y"},
              {"kind": "retargeted", "family": "unreal4 (from bandai)", "path": str(ue4), "up": "y"}]
    for item in items:
        item["export"] = str(Path(item["path"]).with_name(Path(item["path"]).stem + "_blender.bvh"))
    return items


@pytest.mark.slow
def test_blender_imports_every_written_bvh_and_exports_what_reads_back(bvh_dir, tmp_path):
    python = _bpy_python()
    items = _files(bvh_dir, tmp_path)
    job = tmp_path / "job.json"
    job.write_text(json.dumps(items), encoding="utf-8")
    out = tmp_path / "blender.json"
    proc = subprocess.run([str(python), str(HERE / "_blender_side.py"), str(job), str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads(out.read_text(encoding="utf-8"))
    rows = []
    for item, got in zip(items, report["files"]):
        motion = read_bvh(item["path"])
        sk = motion.skeleton
        pos = motion.positions()
        up = item["up"]
        height = _height(pos, up)
        assert got["frames"] == [1, motion.n_frames], item["path"]        # keys run 1..n
        assert got["fps"] == pytest.approx(motion.fps, rel=1e-4)
        heads = np.asarray(got["heads"])[:, [got["names"].index(n) for n in sk.names]]
        err = float(np.abs(heads - pos).max()) / height
        assert err <= TOLERANCE, f"{item['kind']} {item['family']}: Blender's joints {err:.2e} of height off"
        # Blender's export is Z-up, whatever was imported: read back, detected, turned upright
        back = read_bvh(item["export"])
        bpos = back.positions()
        found = detect_up_axis(bpos, back.skeleton.parents, back.skeleton.names)[0]
        assert found == "z", item["export"]
        want = pos if up == "z" else rotate_positions(pos, up_rotation("y", "z"))
        bidx = [back.skeleton.names.index(n) for n in sk.names]
        back_err = float(np.abs(bpos[:, bidx] - want).max()) / height
        assert back_err <= EXPORT_TOLERANCE, f"{item['export']}: {back_err:.2e} of the height off"
        rot = sk.layout()["rot_index"][0]
        root_rot = float(np.abs(motion.channels[:, rot[rot >= 0]]).max()) if (rot >= 0).any() else 0.0
        rows.append((item["kind"], item["family"], err, back_err, root_rot))
        if item.get("source", "").startswith("bandai") and item["kind"] == "round trip":
            assert root_rot <= 1e-6                              # joint_Root stays unrotated
    print(f"\nBlender {report['blender']}: max joint distance / figure height")
    print(f"{'file':<22} {'family / take':<52} {'import':>9} {'export':>9} {'root rot (deg)':>15}")
    for kind, family, err, back_err, root_rot in rows:
        print(f"{kind:<22} {family:<52} {err:9.1e} {back_err:9.1e} {root_rot:15.3g}")


@pytest.mark.slow
def test_a_blender_export_seeds_generation_upright(bvh_dir, tmp_path):
    """Blender's Z-up export as a seed: detected, continued upright, written back Z-up."""
    import motionzoo
    from motionzoo.presets import preset_seed

    python = _bpy_python()
    src = preset_seed("lstm3_long_small")
    export = tmp_path / "seed_blender.bvh"
    job = tmp_path / "job.json"
    job.write_text(json.dumps([{"path": str(src), "export": str(export), "up": "y"}]), encoding="utf-8")
    proc = subprocess.run([str(python), str(HERE / "_blender_side.py"), str(job), str(tmp_path / "o.json")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    model = motionzoo.load("lstm3_long_small")
    out = motionzoo.generate(model, export, 90, include_seed=True)
    pos = out.positions()
    T = out.n_frames - 90
    assert detect_up_axis(pos[T:], out.skeleton.parents)[0] == "z"
    hips = pos[:, out.skeleton.index("Hips")]
    step = np.linalg.norm(np.diff(hips, axis=0), axis=1)
    assert step[T - 1] < 3 * max(np.median(step[:T - 1]), np.median(step[T:]))
    assert 70 < hips[:, 2].min() and hips[:, 2].max() < 110               # cm, standing
