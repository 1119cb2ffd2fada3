"""Figures 1-4 and the skeleton GIF: files are valid images with the expected content."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageSequence

import motionzoo
from conftest import REAL_FAMILIES
from motionzoo import plots
from motionzoo.evaluation import GROUND_TRUTH, EvaluationReport

NAMES = ["Hips", "Spine", "Neck", "LArm", "RArm"]
PARENTS = np.array([-1, 0, 1, 1, 1])


@pytest.fixture
def report():
    rng = np.random.default_rng(0)
    rows = ["LSTM1", "LSTM3", GROUND_TRUTH]
    f, n = 40, 30
    growth = {"LSTM1": 0.03, "LSTM3": 0.01, GROUND_TRUTH: 0.0}
    return EvaluationReport(
        names=rows,
        table={r: {} for r in rows},
        ijv_per_frame={r: growth[r] * np.arange(1, f + 1) for r in rows},
        ijv_per_joint={r: np.array([0.1, 0.5, 1.0, 2.0]) * (growth[r] * 40) for r in rows},
        ijv_per_sample={r: rng.uniform(0, 1, n) * growth[r] * 40 for r in rows},
        energy={r: rng.gamma(2.0, 0.5, n) for r in rows},
        mid={r: np.ones(n) for r in rows},
        joints=np.array([1, 2, 3, 4]),
        joint_names=NAMES[1:],
        settings={"cm_known": True, "retention_block": 10},
        retention_per_block={"LSTM1": np.array([1.0, 0.7, 0.3, 0.05]),
                             "LSTM3": np.array([1.1, 1.0, 0.9, 1.2]), GROUND_TRUTH: np.array([1.0])},
    )


def _png(path):
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_fig1_lines_labels_and_png(report, tmp_path):
    fig = plots.plot_ijv_per_frame(report, tmp_path / "fig1.png")
    ax, = fig.axes
    assert [ln.get_label() for ln in ax.lines] == ["LSTM1", "LSTM3"]
    np.testing.assert_allclose(ax.lines[1].get_ydata(), report.ijv_per_frame["LSTM3"])
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), np.arange(1, 41))
    assert ax.get_xlabel() == "generated frame" and ax.get_ylabel() == "IJV (cm)"
    w, h = _png(tmp_path / "fig1.png")
    assert w > 300 and h > 200
    # a plain dict works too; ground truth only on request
    fig = plots.plot_ijv_per_frame(report, ground_truth=True)
    assert [ln.get_label() for ln in fig.axes[0].lines][-1] == GROUND_TRUTH
    assert len(plots.plot_ijv_per_frame({"a": np.zeros(5)}).axes[0].lines) == 1
    with pytest.raises(ValueError, match=r"'a' must be a \(F,\) array"):
        plots.plot_ijv_per_frame({"a": np.zeros((2, 5))})


def test_fig2_bars_with_joint_names(report, tmp_path):
    fig = plots.plot_ijv_per_joint(report, NAMES, tmp_path / "fig2.png")   # all J names given
    ax, = fig.axes
    assert [t.get_text() for t in ax.get_xticklabels()] == NAMES[1:]
    heights = [p.get_height() for p in ax.patches]
    expected = np.mean([report.ijv_per_joint["LSTM1"], report.ijv_per_joint["LSTM3"]], axis=0)
    np.testing.assert_allclose(heights, expected)                         # ground truth excluded
    _png(tmp_path / "fig2.png")
    fig = plots.plot_ijv_per_joint(report, per_model=True)
    assert len(fig.axes[0].patches) == 8
    with pytest.raises(ValueError, match="joint_names has 2 names"):
        plots.plot_ijv_per_joint(report, ["a", "b"])


def test_fig3_threshold_curves(report, tmp_path):
    t = [0.0, 0.5, 1.0, 100.0]
    fig = plots.plot_ijv_vs_energy(report, t, tmp_path / "fig3.png")
    top, bottom = fig.axes
    assert len(top.lines) == len(bottom.lines) == 3
    e, s = report.energy["LSTM1"], report.ijv_per_sample["LSTM1"]
    np.testing.assert_allclose(top.lines[0].get_ydata()[:3], [s[e > x].mean() for x in t[:3]])
    assert np.isnan(top.lines[0].get_ydata()[3])                          # nothing kept
    np.testing.assert_allclose(bottom.lines[0].get_ydata(), [100 * (e > x).mean() for x in t])
    assert bottom.get_ylabel() == "samples kept (%)" and bottom.get_xlabel() == "energy threshold"
    _png(tmp_path / "fig3.png")
    assert len(plots.plot_ijv_vs_energy(report).axes[0].lines[0].get_xdata()) == 50


def test_fig4_retention_lines_band_and_png(report, tmp_path):
    fig = plots.plot_retention(report, tmp_path / "fig4.png")
    ax, = fig.axes
    labels = [ln.get_label() for ln in ax.lines]
    assert labels == ["LSTM1", "LSTM3", GROUND_TRUTH, "real motion (1)"]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), report.retention_per_block["LSTM1"])
    np.testing.assert_array_equal(ax.lines[1].get_xdata(), [1, 2, 3, 4])
    one = ax.lines[-1]
    assert one.get_linestyle() == "--" and list(one.get_ydata()) == [1.0, 1.0]
    band, = ax.patches                                         # the [0.75, 1.25] band
    ys = band.get_transform().transform(band.get_path().vertices)[:, 1]      # display coordinates
    lo, hi = ax.transData.inverted().transform([[0, ys.min()], [0, ys.max()]])[:, 1]
    assert (lo, hi) == pytest.approx((0.75, 1.25))
    assert ax.get_xlabel() == "block of generated frames (10 frames each)"
    w, h = _png(tmp_path / "fig4.png")
    assert w > 300 and h > 200
    # a plain dict; ground truth left out on request; empty rows are skipped
    fig = plots.plot_retention(report, ground_truth=False)
    assert GROUND_TRUTH not in [ln.get_label() for ln in fig.axes[0].lines]
    fig = plots.plot_retention({"a": np.zeros(0)})
    assert [ln.get_label() for ln in fig.axes[0].lines] == ["real motion (1)"]
    assert "long enough" in fig.axes[0].texts[0].get_text()
    with pytest.raises(ValueError, match=r"'a' must be a \(n_blocks,\) array"):
        plots.plot_retention({"a": np.zeros((2, 3))})


def walking_chain(frames: int) -> np.ndarray:
    t = np.arange(frames)[:, None] * 0.2
    root = np.concatenate([0.02 * t, 0 * t, 0 * t], 1)
    spine = root + [0, 1, 0]
    neck = spine + [0, 0.4, 0]
    arm = np.concatenate([0.6 * np.cos(t), -0.6 * np.abs(np.sin(t)), 0.3 * np.sin(t)], 1)
    return np.stack([root, spine, neck, spine + arm, spine - arm * [1, -1, 1]], axis=1)


def _gif_frames(path):
    with Image.open(path) as im:
        assert im.format == "GIF"
        return [fr.convert("RGB").copy() for fr in ImageSequence.Iterator(im)], im.info.get("duration")


def _count(img, rgb):
    a = np.asarray(img).astype(int)
    return int((np.abs(a - rgb).sum(-1) < 40).sum())


BLUE, GREEN = (31, 119, 180), (44, 160, 44)        # tab:blue, tab:green


def test_gif_seed_blue_generated_green_three_views(tmp_path):
    pos = walking_chain(12)
    out = plots.animate_skeleton(pos.reshape(12, 15), PARENTS, tmp_path / "a.gif", seed_frames=5, fps=10)
    frames, duration = _gif_frames(out)
    assert len(frames) == 12 and duration == 100
    w, h = frames[0].size
    assert w > 2.5 * h                                  # three views side by side
    assert _count(frames[4], BLUE) > 50 and _count(frames[4], GREEN) == 0
    assert _count(frames[5], GREEN) > 50 and _count(frames[5], BLUE) < 5
    # each view draws the skeleton: colour in every third of the image
    a = np.asarray(frames[0])
    for i in range(3):
        assert _count(a[:, i * w // 3:(i + 1) * w // 3], BLUE) > 10


def test_gif_long_sequence_is_subsampled_and_3d_view(tmp_path):
    pos = walking_chain(300)
    out = plots.animate_skeleton(pos, PARENTS, tmp_path / "sub" / "b.gif", seed_frames=100, fps=120,
                                 views=("3d",), max_frames=20)
    frames, duration = _gif_frames(out)
    # stride = max(ceil(300/20)=15, ceil(120/50)=3) -> 20 frames lasting 15/120 s each
    assert len(frames) == 20 and duration in (120, 125, 130)
    assert _count(frames[0], BLUE) > 10 and _count(frames[-1], GREEN) > 10
    assert not list((tmp_path / "sub").glob(".*"))                 # no temporary left behind
    with pytest.raises(ValueError, match=r"positions: expected \(F, 5, 3\)"):
        plots.animate_skeleton(np.zeros((3, 4, 3)), PARENTS, tmp_path / "c.gif")
    with pytest.raises(ValueError, match="views: expected"):
        plots.animate_skeleton(pos[:2], PARENTS, tmp_path / "c.gif", views=("back",))
    assert not (tmp_path / "c.gif").exists()


def test_save_figures_writes_the_paper_figures_and_retention(tmp_path):
    import keras

    from motionzoo.evaluation import evaluate_models
    from motionzoo.plots import save_figures

    rng = np.random.default_rng(0)
    parents = np.array([-1, 0, 1])
    # a rigid chain (offsets 1 and 0.5) whose root wanders: every link is a bone
    root = np.cumsum(rng.normal(size=(4, 22, 3)), axis=1)
    chain = np.concatenate([root, root + [1, 0, 0], root + [1, 0.5, 0]], axis=-1).astype("float32")
    seed, truth = chain[:, :10], chain[:, 10:]
    inputs = keras.Input((10, 9))
    model = keras.Model(inputs, keras.layers.Lambda(lambda x: x[:, -1] * 1.01)(inputs))
    report = evaluate_models({"scale": model}, (seed, truth, parents, ["a", "b", "c"]), n_frames=12,
                             mode="window", verbose=0, retention_block=6)
    paths = save_figures(report, tmp_path / "figs")
    assert sorted(paths) == ["fig1", "fig2", "fig3", "fig4"]
    assert paths["fig4"].name == "fig4_retention.png"
    for path in paths.values():
        assert Image.open(path).format == "PNG"
    assert report.retention_per_block["scale"].shape == (2,)


# --- the skeleton animation: links from the skeleton, ground, rate, views, video (issue 18) ------
def _rest_lengths(skeleton):
    rest = np.linalg.norm(skeleton.offsets, axis=1)
    rest[skeleton.parents < 0] = 0
    return rest


def _connected(child, drawn_to):
    """The drawn links form one tree (every drawn joint reaches the same top joint)."""
    up = dict(zip(child.tolist(), drawn_to.tolist()))
    tops = set()
    for j in set(up) | set(up.values()):
        while j in up:
            j = up[j]
        tops.add(j)
    return len(tops) == 1


@pytest.mark.parametrize("rel, translation", REAL_FAMILIES)
def test_seed_frames_draw_every_link_with_a_rest_length_on_every_family(bvh_dir, rel, translation):
    """Before: links were chosen by rigid_links over seed + generated frames, so CMU's
    zero-length links (a few mm long in generated frames) took 20 of its 30 links with them."""
    motion = motionzoo.read_bvh(bvh_dir / rel)
    sk, pos = motion.skeleton, motion.positions()
    seed = min(60, len(pos))
    # "generated" frames: the real ones with every link wobbling, zero-length ones a few mm long
    rng = np.random.default_rng(0)
    generated = pos[seed:seed + 40] + rng.normal(0, 0.004 * np.ptp(pos[..., 1]), pos[seed:seed + 40].shape)
    whole = np.concatenate([pos[:seed], generated])
    anim = plots.SkeletonAnimation(whole, sk, seed_frames=seed, fps=motion.fps)
    rest = _rest_lengths(sk)
    expected = {sk.names[j] for j in np.flatnonzero(rest > 0)} - set(translation)
    assert {sk.names[j] for j in anim.child} == expected
    if rel.startswith("cmu"):
        assert len(anim.child) == 20 and sk.parents.size == 31       # 10 zero-length links drawn through
    assert _connected(anim.child, anim.drawn_to)
    # a link drawn through a zero-length joint is as long as the child's rest offset
    lengths = np.linalg.norm(pos[:seed, anim.child] - pos[:seed, anim.drawn_to], axis=-1)
    np.testing.assert_allclose(lengths, np.broadcast_to(rest[anim.child], lengths.shape), rtol=1e-4)
    # what the front view draws is those links
    assert len(anim._views[0]["bones"].get_segments()) == 0      # nothing before the first draw
    anim.draw(seed + 5)
    assert len(anim._views[0]["bones"].get_segments()) == len(expected)
    assert plots.drawn_links(sk, pos[:seed])[0].tolist() == anim.child.tolist()
    # a seed that stands still: Bandai's static joint_Root -> Hips is still no bone
    assert plots.drawn_links(sk, np.repeat(pos[:1], 30, axis=0))[0].tolist() == anim.child.tolist()


def test_zero_length_links_are_drawn_through_to_the_nearest_ancestor_with_length():
    names_parents = [-1, 0, 1, 2, 3, 1, 0]          # hips, collar (0), lowerneck (0), head, arm, leg
    offsets = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 10, 0], [10, 0, 0], [-5, 0, 0], [0, -40, 0]])
    child, drawn_to = plots.drawn_links(names_parents, offsets=offsets)
    assert child.tolist() == [3, 4, 5, 6]
    assert drawn_to.tolist() == [0, 3, 0, 0]        # 3 and 5 skip the zero-length 2 and 1
    with pytest.raises(ValueError, match=r"offsets: expected \(7, 3\)"):
        plots.drawn_links(names_parents, offsets=offsets[:3])
    with pytest.raises(ValueError, match="rest offsets .* or seed frames"):
        plots.drawn_links(names_parents)


def test_demo_figure_keeps_its_feet_when_generated_legs_wobble():
    """The demo's synthetic figure had detached feet: its foot and toe links, stretched in the
    generated frames, failed rigid_links over all frames and were dropped. The synthetic data
    is not the cause (its bones are exact); the drawing was."""
    from motionzoo.bvh import Motion
    from motionzoo.data.synthetic import synthetic_channels, synthetic_skeleton

    sk = synthetic_skeleton()
    motion = Motion(sk, synthetic_channels("walk", 80, 30.0, np.random.default_rng(0)), frame_time=1 / 30)
    pos = motion.positions()
    length = np.linalg.norm(pos[:, 1:] - pos[:, sk.parents[1:]], axis=-1)
    assert np.ptp(length, axis=0).max() < 1e-9                        # the data's bones are exact
    gen = pos[40:].copy()
    feet = [sk.names.index(n) for n in ("LeftFoot", "RightFoot", "LeftToe_End", "RightToe_End")]
    gen[::2, feet] += [0, 0, 15.0]                                      # generated feet pulled away
    whole = np.concatenate([pos[:40], gen])
    anim = plots.SkeletonAnimation(whole, sk, seed_frames=40, fps=30)
    assert len(anim.child) == 63 and _connected(anim.child, anim.drawn_to)
    drawn = dict(zip(anim.child.tolist(), anim.drawn_to.tolist()))
    for name, parent in (("LeftFoot", "LeftLegRoll"), ("LeftToeBase", "LeftFoot"),
                         ("RightToe_End", "RightToeBase")):
        assert drawn[sk.names.index(name)] == sk.names.index(parent)


@pytest.mark.parametrize("rel", ["bandai_namco_dataset1/dataset-1_walk_normal_001.bvh",
                                 "cmu_fairmotion/01_01.bvh"])
def test_ground_plane_lies_at_the_lowest_foot(bvh_dir, rel):
    motion = motionzoo.read_bvh(bvh_dir / rel)
    sk, pos = motion.skeleton, motion.positions()
    cm = 1.0 if rel.startswith("bandai") else 2.54 / 0.45     # CMU: inches / 0.45 (its scale)
    foot = [j for j, n in enumerate(sk.names) if "toe" in n.lower() or "foot" in n.lower()]
    lowest = pos[:, foot, 1].min()
    anim = plots.SkeletonAnimation(pos[:300], sk, seed_frames=120, fps=motion.fps)
    assert abs(anim.ground - lowest) * cm < 3.0                  # within 3 cm of the lowest foot
    assert anim.ground == pytest.approx(plots.ground_height(pos[:120, anim.child], "y"))
    side = anim._views[1]["ax"]
    assert any(np.allclose(line.get_ydata(), anim.ground) for line in side.lines)   # the ground line
    assert plots.ground_height(pos[:, :, [0, 2, 1]], "z") == pytest.approx(plots.ground_height(pos))
    with pytest.raises(ValueError, match="up: expected 'x', 'y' or 'z'"):
        plots.ground_height(pos, "w")


def test_views_follow_the_character_and_show_its_path():
    pos = walking_chain(200) * 100                    # 200 frames walking 40 cm per 10 frames
    pos[..., 0] += np.arange(200)[:, None] * 4.0
    anim = plots.SkeletonAnimation(pos, PARENTS, seed_frames=50, fps=30)
    front, side, top = (v["ax"] for v in anim._views)
    path = pos[:, 0] @ anim.facing
    for f in (10, 150):
        anim.draw(f)
        for ax in (front, top):
            lo, hi = ax.get_xlim()
            assert hi - lo < 2.5 * anim.height                   # at the character's scale
            assert lo < path[f, 0] < hi                          # the character is in view
        seed_path, gen_path = anim._views[2]["paths"]
        assert len(seed_path.get_xdata()) == min(f + 1, 50)      # the travelled path, seed part
        assert len(gen_path.get_xdata()) == (0 if f < 50 else f + 1 - 49)
    whole_path = top.lines[0]                                   # the whole path, dotted
    np.testing.assert_allclose(whole_path.get_xdata(), path[:, 0])
    assert np.ptp(path[:, 0]) > 3 * (top.get_xlim()[1] - top.get_xlim()[0])  # not a whole-path box


@pytest.mark.parametrize("fps, n, stride, shown, total_ms, nth", [
    (120.0, 240, 4, 60, 2000, "4th"), (30.00003, 90, 1, 90, 3000, ""), (60.0, 50, 2, 25, 830, "2nd")])
def test_gif_plays_at_the_real_rate_up_to_30_fps(tmp_path, fps, n, stride, shown, total_ms, nth):
    """Before: a 1000-frame take was cut to at most 200 frames (177 at 5 fps)."""
    anim = plots.SkeletonAnimation(walking_chain(n), PARENTS, seed_frames=10, fps=fps)
    assert anim.stride == stride and len(anim.frames) == shown
    note = anim.note.get_text()
    if stride > 1:
        assert f"{fps:g} fps motion: every {nth} frame shown ({fps / stride:g} fps)" in note
    else:
        assert "every frame shown" in note and "th frame" not in note
    out = plots.animate_skeleton(walking_chain(n), PARENTS, tmp_path / "r.gif", seed_frames=10, fps=fps)
    with Image.open(out) as im:
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    assert len(durations) == shown and abs(sum(durations) - total_ms) <= 10
    assert max(durations) - min(durations) <= 10                   # spread evenly, never accumulated


def test_a_1000_frame_take_is_not_cut():
    anim = plots.SkeletonAnimation(walking_chain(1000), PARENTS, seed_frames=100, fps=30)
    assert len(anim.frames) == 1000 and anim.rate == 30 and "every frame" in anim.note.get_text()
    capped = plots.SkeletonAnimation(walking_chain(1000), PARENTS, seed_frames=100, fps=30, max_frames=300)
    assert capped.stride == 4 and "every 4th frame shown (7.5 fps)" in capped.note.get_text()


def test_mp4_is_written_when_imageio_ffmpeg_is_installed(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = plots.animate_skeleton(walking_chain(90), PARENTS, tmp_path / "v.mp4", seed_frames=10, fps=60)
    assert out.read_bytes()[4:8] == b"ftyp"
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 45 and seconds == pytest.approx(1.5, abs=0.05)
    assert not list(tmp_path.glob(".*"))


def test_mp4_without_imageio_ffmpeg_says_what_to_install(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(ValueError, match=r"needs imageio-ffmpeg: pip install 'motionzoo\[video\]'"):
        plots.animate_skeleton(walking_chain(5), PARENTS, tmp_path / "v.mp4")
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match=r"expected a .gif or .mp4 file, found '.avi'"):
        plots.animate_skeleton(walking_chain(5), PARENTS, tmp_path / "v.avi")


def test_3d_view_is_a_perspective_view(tmp_path):
    anim = plots.SkeletonAnimation(walking_chain(20), PARENTS, seed_frames=5, fps=30, views=("3d",))
    ax = anim._views[0]["ax"]
    assert ax.name == "3d" and np.isfinite(ax._focal_length)      # perspective (ortho: infinite)
    frame = anim.render(3)
    assert _count(frame, BLUE) > 10 and _count(anim.render(10), GREEN) > 10


@pytest.mark.slow
def test_cli_generate_view_3d_gif_mp4_and_a_bad_view_names_the_choices(tmp_path, capsys):
    from motionzoo.cli import main

    out = tmp_path / "x.gif"
    assert main(["generate", "--preset", "lstm3_long_small", "--frames", "5", "--out", str(out),
                 "--view", "3d"]) == 0
    frames, _ = _gif_frames(out)
    assert len(frames) == 65 and _count(frames[0], BLUE) > 10
    video = tmp_path / "x.mp4"
    rc = main(["generate", "--preset", "lstm3_long_small", "--frames", "5", "--out", str(video)])
    try:
        import imageio_ffmpeg
    except ImportError:
        assert rc == 1 and not video.exists()
        assert "needs imageio-ffmpeg: pip install 'motionzoo[video]'" in capsys.readouterr().err
    else:
        assert rc == 0 and imageio_ffmpeg.count_frames_and_secs(str(video))[0] == 65
    with pytest.raises(SystemExit) as exit_info:
        main(["generate", "--preset", "lstm3_long_small", "--out", str(tmp_path / "y.gif"),
              "--view", "front,back"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "argument --view: expected one or more of front, side, top, 3d" in err and "'front,back'" in err


def test_front_view_faces_the_character_whatever_its_heading(bvh_dir):
    """The synthetic demo walks at 45 degrees: its front and side views were the same picture."""
    motion = motionzoo.read_bvh(bvh_dir / "cmu_fairmotion" / "01_01.bvh")
    pos = motion.positions()[:200]
    a = np.radians(60)
    turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    straight = plots.SkeletonAnimation(pos, motion.skeleton, seed_frames=100, fps=motion.fps)
    turned = plots.SkeletonAnimation(pos @ turn.T, motion.skeleton, seed_frames=100, fps=motion.fps)
    np.testing.assert_allclose(turned.facing, turn @ straight.facing, atol=1e-9)
    np.testing.assert_allclose(turned.positions, straight.positions, atol=1e-6)   # the same pictures
    left = straight.facing[:, 0]
    names = motion.skeleton.names
    hips = pos[:100, names.index("LeftUpLeg")] - pos[:100, names.index("RightUpLeg")]
    assert (hips @ left).mean() > 0.9 * np.linalg.norm(hips, axis=1).mean()      # its left is +x on screen
    data_axes = plots.SkeletonAnimation(pos @ turn.T, motion.skeleton, seed_frames=100, fps=motion.fps,
                                        face=False)
    np.testing.assert_allclose(data_axes.facing, np.eye(3))
