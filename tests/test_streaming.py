"""Long generations are written to .bvh / .npz in parts, equal to the one-shot file (issue 21 #6)."""
from __future__ import annotations

import numpy as np
import pytest

import motionzoo
from motionzoo import synthesis
from motionzoo.bvh import Motion, read_bvh
from motionzoo.bvh.axes import rotate_positions, rotate_skeleton, up_rotation
from motionzoo.bvh.ik import positions_to_bvh
from motionzoo.cli import main
from motionzoo.export import save_generated, stream_generated
from motionzoo.presets import preset_seed
from motionzoo.synthesis import generate, generate_chunks, load_npz, prepare_seed

N, CHUNK = 230, 50


@pytest.fixture(scope="module")
def preset():
    return motionzoo.load("lstm3_long_small")


def _one_shot(model, seed_path, out, include_seed=True):
    """The file as `motionzoo generate` wrote it before streaming: the whole take, then one write."""
    prepared = prepare_seed(model, seed_path)
    seed = prepared.frames
    generated = generate(model, seed[None], N)[0]
    whole = np.concatenate([seed, generated]) if include_seed else generated
    save_generated(out, prepared.to_seed_axes(whole), seed_frames=len(seed) if include_seed else 0,
                   skeleton=prepared.seed_skeleton, fps=prepared.fps,
                   cm_per_unit=model.conventions.cm_per_unit,
                   reference=prepared.reference(include_seed))
    return prepared


def _cli(out, seed_path, *extra):
    return main(["generate", "--preset", "lstm3_long_small", "--seed", str(seed_path), "--frames",
                 str(N), "--out", str(out), *extra])


def _zup_seed(tmp_path):
    """The preset's own clip as Blender would export it: Z up, so each part goes back to Z."""
    motion = read_bvh(preset_seed("lstm3_long_small"))
    R = up_rotation("y", "z")
    path = tmp_path / "seed_zup.bvh"
    positions_to_bvh(rotate_positions(motion.positions(), R), rotate_skeleton(motion.skeleton, R), path,
                     frame_time=motion.frame_time, reference=False)
    return path


@pytest.mark.parametrize("zup", [False, True])
def test_streamed_npz_equals_the_one_shot_file(preset, tmp_path, monkeypatch, zup):
    seed_path = _zup_seed(tmp_path) if zup else preset_seed("lstm3_long_small")
    ref = tmp_path / "one.npz"
    prepared = _one_shot(preset, seed_path, ref)
    assert prepared.converted == zup
    monkeypatch.setattr(synthesis, "STREAM_CHUNK", CHUNK)
    calls = []
    real = synthesis._RootCarry.decode
    monkeypatch.setattr(synthesis._RootCarry, "decode",
                        lambda self, f: calls.append(f.shape) or real(self, f))
    out = tmp_path / "parts.npz"
    assert _cli(out, seed_path) == 0
    assert [c[1] for c in calls] == [50, 50, 50, 50, 30]           # five parts, root carried on
    a, b = load_npz(ref), load_npz(out)
    assert a.keys() == b.keys() and b["positions"].shape == (60 + N, 22, 3) and b["seed_frames"] == 60
    extent = float(np.ptp(a["positions"].reshape(-1, 3), axis=0).max())
    np.testing.assert_allclose(b["positions"], a["positions"], atol=1e-5 * extent, rtol=0)
    assert (a["fps"], a["seed_frames"], a["joint_names"], a["cm_per_unit"]) == \
        (b["fps"], b["seed_frames"], b["joint_names"], b["cm_per_unit"])
    np.testing.assert_array_equal(a["parents"], b["parents"])
    # the root travels and turns: a take whose integration would show a restart at a boundary
    hips = b["positions"][:, b["joint_names"].index("Hips")]
    assert np.linalg.norm(hips[-1] - hips[0]) > 0.05 * extent


@pytest.mark.parametrize("include_seed", [False, True])
def test_streamed_bvh_equals_the_one_shot_file(preset, tmp_path, monkeypatch, include_seed):
    seed_path = preset_seed("lstm3_long_small")
    ref = tmp_path / "one.bvh"
    _one_shot(preset, seed_path, ref, include_seed=include_seed)
    monkeypatch.setattr(synthesis, "STREAM_CHUNK", CHUNK)
    out = tmp_path / "parts.bvh"
    assert _cli(out, seed_path, *([] if include_seed else ["--no-seed"])) == 0
    a, b = read_bvh(ref), read_bvh(out)
    assert b.n_frames == N + (60 if include_seed else 0) and a.frame_time == b.frame_time
    assert a.skeleton.names == b.skeleton.names
    np.testing.assert_allclose(b.skeleton.offsets, a.skeleton.offsets, atol=1e-9)
    np.testing.assert_allclose(b.channels, a.channels, atol=1e-4, rtol=0)


def test_euler_angles_stay_continuous_across_parts(synthetic_take):
    """A take that turns twice around: the root's yaw runs on past 180 degrees in every part."""
    from motionzoo.bvh.ik import positions_to_channels

    sk = synthetic_take.skeleton
    pos = synthetic_take.positions()[:120]
    pos = pos - pos[:, :1]                                              # turning on the spot
    yaw = np.radians(np.linspace(0.0, 720.0, len(pos)))
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((len(pos), 3, 3))
    R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, s, 1.0, -s, c
    pos = np.einsum("fij,fkj->fki", R, pos)
    whole = positions_to_channels(pos, sk)
    parts, previous = [], None
    for first in range(0, len(pos), 50):
        parts.append(positions_to_channels(pos[first:first + 50], sk, first_frame=first, previous=previous))
        previous = parts[-1][-1]
    np.testing.assert_allclose(np.concatenate(parts), whole, atol=1e-6, rtol=0)
    assert np.ptp(whole[:, 3:6]) > 600                                  # unwrapped: runs past 360
    restarted = positions_to_channels(pos[50:100], sk)                 # without the frame before
    assert np.abs(restarted - whole[50:100]).max() > 300


def _global_model(J, T):
    keras = pytest.importorskip("keras")
    keras.utils.set_random_seed(3)
    return motionzoo.build("lstm1", input_dim=3 * J, units=8)


@pytest.fixture(scope="module")
def synthetic_take(synthetic_paths):
    return read_bvh(synthetic_paths[0])


@pytest.mark.parametrize("mode", ["stateful", "window"])
def test_chunks_continue_one_another_exactly_for_a_global_model(synthetic_take, mode):
    pos = synthetic_take.positions()[:60].reshape(60, -1).astype(np.float32)
    J, T = synthetic_take.skeleton.n_joints, 20
    model = _global_model(J, T)
    seeds = np.stack([pos[:T], pos[10:10 + T], pos[30:30 + T]])        # three seeds, two batches
    kw = dict(mode=mode, batch_size=2, constrain_bones=True, parents=synthetic_take.skeleton.parents)
    n = 40 if mode == "window" else N
    whole = generate(model, seeds, n, **kw)
    parts = list(generate_chunks(model, seeds, n, chunk=7 if mode == "window" else CHUNK, **kw))
    assert [p.shape[1] for p in parts][-1] == (n % 7 or 7 if mode == "window" else 30)
    np.testing.assert_allclose(np.concatenate(parts, axis=1), whole, atol=1e-6, rtol=0)
    single = list(generate_chunks(model, seeds[0], n, chunk=CHUNK, **kw))   # one (T, 3J) window
    np.testing.assert_allclose(np.concatenate(single), generate(model, seeds[0], n, **kw), atol=1e-6, rtol=0)


def test_streamed_files_of_a_global_model_equal_the_one_shot_files(synthetic_take, tmp_path):
    sk = synthetic_take.skeleton
    T = 20
    pos = synthetic_take.positions()[:T].reshape(T, -1).astype(np.float32)
    model = _global_model(sk.n_joints, T)
    reference = Motion(sk, synthetic_take.channels[T - 1:T], synthetic_take.frame_time)
    whole = generate(model, pos, N)
    for suffix in (".npz", ".bvh"):
        save_generated(tmp_path / f"one{suffix}", whole, fps=30, skeleton=sk, reference=reference)
        stream_generated(tmp_path / f"parts{suffix}", generate_chunks(model, pos, N, chunk=CHUNK), N,
                         fps=30, skeleton=sk, reference=reference)
    a, b = load_npz(tmp_path / "one.npz"), load_npz(tmp_path / "parts.npz")
    np.testing.assert_array_equal(b["positions"], a["positions"])
    assert a["joint_names"] == b["joint_names"]
    a, b = read_bvh(tmp_path / "one.bvh"), read_bvh(tmp_path / "parts.bvh")
    np.testing.assert_allclose(b.channels, a.channels, atol=1e-4, rtol=0)
    np.testing.assert_allclose(b.skeleton.offsets, a.skeleton.offsets, atol=1e-9)


def test_a_take_too_large_for_memory_in_one_piece_is_still_written_in_parts(preset, tmp_path,
                                                                              monkeypatch, capsys):
    per_frame = 66 * synthesis._BYTES_PER_VALUE
    monkeypatch.setattr(synthesis, "available_memory", lambda: 100 * per_frame)
    seed = prepare_seed(preset, preset_seed("lstm3_long_small")).frames
    with pytest.raises(ValueError, match="230 frames of 1 seed"):   # the whole take does not fit
        generate(preset, seed[None], N)
    assert _cli(tmp_path / "x.gif", preset_seed("lstm3_long_small")) == 1   # drawn: whole take
    assert "at most 100 frames fit" in capsys.readouterr().err
    assert _cli(tmp_path / "x.bvh", preset_seed("lstm3_long_small"), "--fix-feet") == 1
    assert "--fix-feet needs the whole take in memory" in capsys.readouterr().err
    monkeypatch.setattr(synthesis, "STREAM_CHUNK", CHUNK)
    for suffix in (".npz", ".bvh"):
        assert _cli(tmp_path / f"x{suffix}", preset_seed("lstm3_long_small")) == 0
    assert load_npz(tmp_path / "x.npz")["positions"].shape == (60 + N, 22, 3)
    assert read_bvh(tmp_path / "x.bvh").n_frames == 60 + N


def test_a_streamed_file_is_bounded_by_the_free_disk_space(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(synthesis, "disk_free", lambda folder: 10**6)
    out = tmp_path / "x.npz"
    code = main(["generate", "--preset", "lstm3_long_small", "--frames", "1000000000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists() and list(tmp_path.iterdir()) == []
    # the seed's 60 frames are written too
    assert f"{out}: 1,000,000,060 frames take about 245.9 GiB in the file; 0.0 GiB is free in" in err
    assert "at most 3,787 frames fit" in err and "Traceback" not in err


@pytest.mark.parametrize("suffix", [".npz", ".bvh"])
@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_interrupted_stream_leaves_no_file(synthetic_take, tmp_path, suffix, error):
    sk = synthetic_take.skeleton
    pos = synthetic_take.positions().reshape(synthetic_take.n_frames, -1)

    def parts():
        yield pos[:50]
        yield pos[50:100]
        raise error("stopped")

    with pytest.raises(error):
        stream_generated(tmp_path / f"x{suffix}", parts(), 150, fps=30, skeleton=sk)
    assert list(tmp_path.iterdir()) == []
    # parts that do not add up to the frames announced: refused, nothing left either
    with pytest.raises(ValueError, match="150"):
        stream_generated(tmp_path / f"x{suffix}", iter([pos[:50], pos[50:100]]), 150, fps=30, skeleton=sk)
    assert list(tmp_path.iterdir()) == []
    bad = pos[:60].copy()
    bad[55, 4] = np.nan
    with pytest.raises(ValueError, match="frame 155"):
        stream_generated(tmp_path / f"x{suffix}", iter([pos[:50], pos[:50], bad]), 160, fps=30,
                         skeleton=sk)
    assert list(tmp_path.iterdir()) == []


def test_drawings_are_not_streamed(tmp_path):
    with pytest.raises(ValueError, match="only .bvh and .npz are written in parts"):
        stream_generated(tmp_path / "x.gif", iter([]), 0, fps=30)
    with pytest.raises(ValueError, match="array of global positions"):
        generate_chunks(None, preset_seed("lstm3_long_small"), 10)


def test_divergence_is_reported_at_the_takes_frame_from_the_part_it_happens_in():
    class Drifting:
        """Any callable mapping (B, T, D) to the next frame: +1 per frame, NaN from the 121st on."""

        calls = 0

        def __call__(self, x, training=False):
            Drifting.calls += 1
            y = x[:, -1] + 1.0
            return y * float("nan") if Drifting.calls > 120 else y

    seed = np.zeros((10, 6), np.float32)
    parts = generate_chunks(Drifting(), seed, 200, chunk=50)
    got = [next(parts), next(parts)]
    np.testing.assert_allclose(np.concatenate(got)[:, 0], np.arange(1, 101))   # the window goes on
    with pytest.raises(synthesis.GenerationDiverged) as info:
        next(parts)
    assert info.value.frame == 120 and "generated frame 120" in str(info.value)
    assert info.value.frames.shape == (50, 6) and np.isfinite(info.value.frames[:20]).all()
