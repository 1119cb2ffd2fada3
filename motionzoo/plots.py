"""Figures 1-3 of Khan et al. (2017), a retention figure (Fig. 4) and a skeleton animation (GIF).

Every function builds a ``matplotlib.figure.Figure`` on an Agg canvas (no pyplot,
no GUI, no global backend switch, nothing shown), returns it, and saves a PNG/GIF
when ``path`` is given.

- :func:`plot_ijv_per_frame` (Fig. 1): IJV per generated frame, one line per model.
- :func:`plot_ijv_per_joint` (Fig. 2): IJV per joint, averaged over models, joint names on the axis.
- :func:`plot_ijv_vs_energy` (Fig. 3): IJV on the samples whose energy exceeds a threshold
  (top) and the share of samples kept (bottom), against the threshold.
- :func:`plot_retention` (Fig. 4, not in the paper): motion kept per block of generated frames
  relative to the real continuations, one line per model; 1 moves like the data, ~0 froze.
- :func:`animate_skeleton` (GIF or MP4, through :class:`SkeletonAnimation`): seed frames in
  blue, generated frames in green, front/side/top views that follow the character over a ground
  plane, or a perspective ``3d`` view; the links come from the skeleton (:func:`drawn_links`).

Example:
    >>> from motionzoo import plots
    >>> report = motionzoo.evaluate_models({"LSTM3": m3}, test_ds)               # doctest: +SKIP
    >>> plots.plot_ijv_per_frame(report, path="fig1.png")                       # doctest: +SKIP
    >>> plots.animate_skeleton(np.concatenate([seed, gen]), ds.skeleton, "walk.gif",
    ...                        seed_frames=len(seed), fps=ds.fps)               # doctest: +SKIP
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from motionzoo._io import atomic_path
from motionzoo.evaluation import GROUND_TRUTH, EvaluationReport
from motionzoo.layout import to_joints

__all__ = ["plot_ijv_per_frame", "plot_ijv_per_joint", "plot_ijv_vs_energy", "plot_retention", "save_figures",
           "animate_skeleton", "SkeletonAnimation", "drawn_links", "ground_height", "plot_pose_strip",
           "SEED_COLOR", "GENERATED_COLOR", "VIEWS", "VIDEO_FORMATS"]

SEED_COLOR = "tab:blue"
GENERATED_COLOR = "tab:green"
# GIF frame delays are whole hundredths of a second and viewers slow down anything under
# 2/100 s, so animations play at most 50 frames per second (longer strides beyond that)
_GIF_MAX_FPS = 50.0


def _figure(**kwargs) -> Figure:
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | os.PathLike | None) -> Figure:
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, format="png", dpi=fig.dpi, bbox_inches="tight")
    return fig


def _ijv_label(report: Any) -> str:
    if isinstance(report, EvaluationReport) and not report.settings.get("cm_known", True):
        return "IJV (data units)"
    return "IJV (cm)"


def plot_ijv_per_frame(report: EvaluationReport | Mapping[str, np.ndarray],
                       path: str | os.PathLike | None = None, *, ground_truth: bool = False,
                       title: str | None = "IJV per generated frame") -> Figure:
    """Fig. 1: IJV at each generated frame, averaged over samples, one line per model.

    Args:
        report: an :class:`~motionzoo.evaluation.EvaluationReport`, or a dict name -> (F,) array.
        path: PNG written when given.
        ground_truth: also draw the ground-truth row (dashed grey) when the report has one.
        title: axes title, or None.

    Returns:
        The Figure (one axes; one line per model).

    Example:
        >>> fig = plot_ijv_per_frame({"LSTM3": np.linspace(0, 1, 400)})
        >>> len(fig.axes[0].lines)
        1
    """
    curves = dict(report.ijv_per_frame) if isinstance(report, EvaluationReport) else dict(report)
    if not curves:
        raise ValueError("plot_ijv_per_frame: nothing to plot; expected at least one model")
    fig = _figure(figsize=(7, 4), dpi=100)
    ax = fig.add_subplot()
    for name, values in curves.items():
        values = np.asarray(values, dtype=float)
        if values.ndim != 1:
            raise ValueError(f"plot_ijv_per_frame: {name!r} must be a (F,) array, found shape {values.shape}")
        if name == GROUND_TRUTH:
            if ground_truth:
                ax.plot(np.arange(1, values.size + 1), values, "--", color="grey", label=name)
            continue
        ax.plot(np.arange(1, values.size + 1), values, label=str(name))
    ax.set_xlabel("generated frame")
    ax.set_ylabel(_ijv_label(report))
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def _bone_names(report: EvaluationReport, joint_names: Sequence[str] | None) -> list[str]:
    k = report.joints.size
    if joint_names is None:
        return list(report.joint_names) if report.joint_names else [str(j) for j in report.joints]
    names = [str(n) for n in joint_names]
    if len(names) == k:
        return names
    if len(names) > int(report.joints.max()):            # all J names: keep the joints with a parent
        return [names[j] for j in report.joints]
    raise ValueError(
        f"plot_ijv_per_joint: joint_names has {len(names)} names; expected {k} (one per counted link) "
        f"or all joints (more than {int(report.joints.max())})")


def plot_ijv_per_joint(report: EvaluationReport, joint_names: Sequence[str] | None = None,
                       path: str | os.PathLike | None = None, *, per_model: bool = False,
                       title: str | None = "IJV per joint") -> Figure:
    """Fig. 2: IJV of each joint (its bone to the parent), averaged over models, samples and frames.

    Only the links the report counted (its ``joints``: the rigid links, e.g. without
    Bandai-Namco's Hips -> joint_Root translation link) have a bar.

    Args:
        report: an :class:`~motionzoo.evaluation.EvaluationReport`.
        joint_names: all J joint names, or the K names of the counted joints; default the
            report's.
        path: PNG written when given.
        per_model: one bar group per model instead of the average over models.
        title: axes title, or None.

    Returns:
        The Figure (one axes, one bar per joint; joint names as x tick labels).
    """
    names = _bone_names(report, joint_names)
    models = [n for n in report.names if n != GROUND_TRUTH] or list(report.names)
    k = len(names)
    fig = _figure(figsize=(max(6.0, 0.28 * k + 2), 4.5), dpi=100)
    ax = fig.add_subplot()
    x = np.arange(k)
    if per_model:
        width = 0.8 / len(models)
        for i, name in enumerate(models):
            ax.bar(x + (i - (len(models) - 1) / 2) * width, report.ijv_per_joint[name], width, label=name)
        ax.legend()
    else:
        ax.bar(x, np.mean([report.ijv_per_joint[n] for n in models], axis=0), 0.8, color="tab:red",
               label="mean of " + ", ".join(models))
    ax.set_xticks(x, names, rotation=90, fontsize=8)
    ax.set_xlim(-0.6, k - 0.4)
    ax.set_xlabel("joint")
    ax.set_ylabel(_ijv_label(report))
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)


def plot_ijv_vs_energy(report: EvaluationReport, thresholds: Sequence[float] | None = None,
                       path: str | os.PathLike | None = None, *,
                       title: str | None = "IJV against motion energy") -> Figure:
    """Fig. 3: IJV on samples whose energy exceeds each threshold (top), share kept (bottom).

    Args:
        report: an :class:`~motionzoo.evaluation.EvaluationReport`.
        thresholds: energy thresholds; default 50 steps from 0 to the 95th percentile of all
            rows' sample energies.
        path: PNG written when given.
        title: figure title, or None.

    Returns:
        The Figure: two axes sharing x, one line per row (models and ground truth) in each.
        Where no sample of a row is kept its top line has a gap (NaN).
    """
    if thresholds is None:
        every = np.concatenate([report.energy[n] for n in report.names])
        top = float(np.quantile(every, 0.95)) if every.size else 1.0
        thresholds = np.linspace(0.0, top if top > 0 else 1.0, 50)
    t = np.asarray(thresholds, dtype=float).reshape(-1)
    ijv, kept = report.ijv_above_energy(t)
    fig = _figure(figsize=(7, 6), dpi=100)
    ax_top, ax_bottom = fig.subplots(2, 1, sharex=True)
    for name in report.names:
        style = dict(color="grey", linestyle="--") if name == GROUND_TRUTH else {}
        ax_top.plot(t, ijv[name], label=name, **style)
        ax_bottom.plot(t, 100 * kept[name], label=name, **style)
    ax_top.set_ylabel(_ijv_label(report).replace("IJV", "IJV of kept samples"))
    ax_bottom.set_ylabel("samples kept (%)")
    ax_bottom.set_xlabel("energy threshold")
    ax_bottom.set_ylim(0, 102)
    for ax in (ax_top, ax_bottom):
        ax.grid(alpha=0.3)
    ax_top.legend()
    if title:
        fig.suptitle(title)
    return _save(fig, path)


RETENTION_BAND = (0.75, 1.25)


def plot_retention(report: EvaluationReport | Mapping[str, np.ndarray], path: str | os.PathLike | None = None,
                   *, ground_truth: bool = True, block: int | None = None,
                   title: str | None = "Motion kept per block of generated frames") -> Figure:
    """Fig. 4: retention (per-step motion relative to the real continuations) per block, per model.

    One line per model over the blocks of generated frames; a shaded band at
    [0.75, 1.25] (moving like the data) and a dashed line at 1. A line falling to 0 is a
    model that froze; one climbing far above the band exploded. See
    :func:`motionzoo.metrics.retention`.

    Args:
        report: an :class:`~motionzoo.evaluation.EvaluationReport`, or a dict name -> (n_blocks,).
        path: PNG written when given.
        ground_truth: also draw the ground-truth row (dashed grey) when it has blocks.
        block: frames per block, for the x axis; default the report's ``retention_block``.
        title: axes title, or None.

    Returns:
        The Figure (one axes; one line per model with at least one block, the line at 1 last).

    Example:
        >>> fig = plot_retention({"LSTM3": np.array([1.0, 0.6, 0.2])}, block=100)
        >>> [ln.get_label() for ln in fig.axes[0].lines]
        ['LSTM3', 'real motion (1)']
    """
    if isinstance(report, EvaluationReport):
        curves = dict(report.retention_per_block)
        if block is None:
            block = report.settings.get("retention_block")
    else:
        curves = dict(report)
    fig = _figure(figsize=(7, 4), dpi=100)
    ax = fig.add_subplot()
    ax.axhspan(*RETENTION_BAND, color="tab:green", alpha=0.12, lw=0,
               label=f"{RETENTION_BAND[0]:g}-{RETENTION_BAND[1]:g}")
    top, n_max = 1.5, 1
    for name, values in curves.items():
        values = np.asarray(values, dtype=float)
        if values.ndim != 1:
            raise ValueError(f"plot_retention: {name!r} must be a (n_blocks,) array, "
                             f"found shape {values.shape}")
        if values.size == 0 or (name == GROUND_TRUTH and not ground_truth):
            continue
        x = np.arange(1, values.size + 1)
        style = dict(color="grey", linestyle="--") if name == GROUND_TRUTH else {}
        ax.plot(x, values, marker="o", ms=3, label=str(name), **style)
        finite = values[np.isfinite(values)]
        if finite.size:
            top = max(top, float(finite.max()) * 1.08)
        n_max = max(n_max, values.size)
    ax.axhline(1.0, color="black", linestyle="--", lw=1, label="real motion (1)")
    if not any(ln.get_label() != "real motion (1)" for ln in ax.lines):
        ax.text(0.5, 0.5, "no block of generated frames long enough", transform=ax.transAxes,
                ha="center", va="center", color="grey")
    ax.set_xlim(0.5, n_max + 0.5)
    if n_max <= 20:
        ax.set_xticks(np.arange(1, n_max + 1))
    else:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylim(0, top)
    ax.set_xlabel("block of generated frames" + (f" ({int(block)} frames each)" if block else ""))
    ax.set_ylabel("retention (mean step / real mean step)")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


# --- skeleton animation -------------------------------------------------------------------
_AXES = {"x": 0, "y": 1, "z": 2}
#: The views :func:`animate_skeleton` draws: orthographic ``front``, ``side``, ``top``; perspective ``3d``.
VIEWS = ("front", "side", "top", "3d")
#: The files :func:`animate_skeleton` writes, by extension (``.mp4`` needs the ``[video]`` extra).
VIDEO_FORMATS = (".gif", ".mp4")


def save_figures(report: EvaluationReport, directory: str | os.PathLike) -> dict[str, Path]:
    """Write the paper's Figs. 1-3 and the retention figure (Fig. 4) for ``report`` as PNG files.

    Files: ``fig1_ijv_per_frame.png``, ``fig2_ijv_per_joint.png``, ``fig3_ijv_vs_energy.png``,
    ``fig4_retention.png``.

    Args:
        report: an :class:`EvaluationReport` (its joint names label Fig. 2).
        directory: output directory (created).

    Returns:
        ``{"fig1": path, "fig2": path, "fig3": path, "fig4": path}``.

    Example:
        >>> paths = save_figures(evaluate_models({"LSTM3": model}, test), "eval")   # doctest: +SKIP
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {"fig1": directory / "fig1_ijv_per_frame.png",
             "fig2": directory / "fig2_ijv_per_joint.png",
             "fig3": directory / "fig3_ijv_vs_energy.png",
             "fig4": directory / "fig4_retention.png"}
    plot_ijv_per_frame(report, path=paths["fig1"])
    plot_ijv_per_joint(report, path=paths["fig2"])
    plot_ijv_vs_energy(report, path=paths["fig3"])
    plot_retention(report, path=paths["fig4"])
    return paths


def _view_axes(view: str, up: str) -> tuple[int, int]:
    """(horizontal, vertical) coordinate indices of an orthographic view."""
    u = _AXES[up]
    rest = [i for i in range(3) if i != u]          # the two ground-plane axes, in x, y, z order
    if view == "front":
        return rest[0], u
    if view == "side":
        return rest[1], u
    if view == "top":
        return rest[0], rest[1]
    raise ValueError(f"animate_skeleton: views: expected any of {', '.join(map(repr, VIEWS))}, "
                     f"found {view!r}")


def _skeleton_parts(skeleton: Any, offsets: Any = None, *, where: str = "animate_skeleton"
                    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(parents (J,), rest offsets (J, 3) or None, "has position channels" (J,) or None) of a
    ``Skeleton`` (anything with ``parents``, ``offsets`` and ``channels``) or of parent indices."""
    moving = None
    if hasattr(skeleton, "parents"):
        parents = np.asarray(skeleton.parents, dtype=int).reshape(-1)
        if offsets is None:
            offsets = getattr(skeleton, "offsets", None)
        channels = getattr(skeleton, "channels", None)
        if channels is not None and len(channels) == parents.size:
            moving = np.array([any(str(c).lower().endswith("position") for c in ch) for ch in channels],
                              dtype=bool)
    else:
        parents = np.asarray(skeleton, dtype=int).reshape(-1)
    if offsets is not None:
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (parents.size, 3):
            raise ValueError(f"{where}: offsets: expected ({parents.size}, 3) rest offsets, one per "
                             f"joint, found shape {offsets.shape}")
    return parents, offsets, moving


def _links(parents: np.ndarray, offsets: np.ndarray | None, moving: np.ndarray | None,
           real: np.ndarray | None, *, rtol: float) -> tuple[np.ndarray, np.ndarray]:
    """drawn_links on checked parts; ``real`` (F, J, 3) frames whose link lengths are trusted."""
    J = parents.size
    has_parent = parents >= 0
    up = np.where(has_parent, parents, np.arange(J))
    if offsets is not None:
        rest = np.linalg.norm(offsets, axis=1)
        tiny_rel = 1e-9
    elif real is not None and real.shape[0]:
        rest = np.median(np.linalg.norm(real - real[:, up], axis=-1), axis=0)
        tiny_rel = 1e-4                               # positions stored as float32
    else:
        raise ValueError("drawn_links: expected rest offsets (a Skeleton, or offsets=) or seed frames")
    rest = np.where(has_parent, rest, 0.0)
    zero = has_parent & (rest <= tiny_rel * max(float(rest.max(initial=0.0)), 1e-300))
    top = np.arange(J)                    # where a joint's children are drawn from
    for j in range(J):                    # parents precede children: one pass over the joints
        if zero[j]:
            top[j] = top[parents[j]]
    child = np.flatnonzero(has_parent & ~zero)
    anchor = top[parents[child]]
    if real is not None and real.shape[0] > 1 and child.size:
        length = np.linalg.norm(real[:, child] - real[:, anchor], axis=-1)     # (F, K)
        extent = float(np.ptp(real.reshape(-1, 3), axis=0).max())
        varies = np.ptp(length, axis=0) > rtol * length.mean(0) + 1e-6 * extent
        if moving is not None:
            # a static root above a joint with position channels is a placeholder whose child
            # carries the world translation (Bandai-Namco), even where the seed stands still
            static = np.ptp(real[:, anchor], axis=0).max(-1) <= 1e-6 * extent
            varies |= (parents[anchor] < 0) & static
            varies &= moving[child]       # a child without position channels is a bone by its channels
        if not varies.all():
            child, anchor = child[~varies], anchor[~varies]
    return child, anchor


def drawn_links(skeleton: Any, seed: Any = None, *, offsets: Any = None,
                rtol: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The links a skeleton picture draws, from the skeleton and real frames, never generated ones.

    - Every link with a non-zero rest length (the joint's OFFSET) is drawn.
    - A zero-length link (CMU's LHipJoint, LeftCollar, lowerback: a joint at its parent) is
      drawn through: its children are drawn to the nearest ancestor with a rest length (or a
      root), so the figure stays connected.
    - Translation links are left out: a link whose child carries position channels and whose
      length changes over the seed frames by more than ``rtol``, or that hangs from a root
      which stays put over the seed (Bandai-Namco's static ``joint_Root`` -> ``Hips`` carries
      the world translation; drawn, it is a line to the world origin). With bare parents there
      are no channels: a link whose length changes by more than ``rtol`` is left out.

    Args:
        skeleton: a :class:`motionzoo.bvh.Skeleton` (parents, rest offsets and channels), or
            (J,) parent indices; with bare parents, rest lengths come from ``offsets`` or else
            from the seed frames (their median link length), and any link may be a translation.
        seed: (F, J, 3) or (F, 3J) real frames (the seed window), or None.
        offsets: (J, 3) rest offsets, overriding the skeleton's.
        rtol: the change in length, relative to the link's mean over the seed, beyond which a
            link is a translation (not a bone); default 0.02 for a Skeleton (only children with
            position channels are checked) and 0.5 for bare parents (every link is checked).

    Returns:
        ``(child (K,), drawn_to (K,))``: the segments ``positions[:, child]`` to
        ``positions[:, drawn_to]``.

    Raises:
        ValueError: no rest offsets and no seed frames, or arrays of the wrong shape.

    Example:
        >>> parents = [-1, 0, 1, 2]                     # hips, a zero-length collar, arm, hand
        >>> offsets = [[0, 0, 0], [0, 0, 0], [10, 0, 0], [20, 0, 0]]
        >>> child, drawn_to = drawn_links(parents, offsets=offsets)
        >>> child.tolist(), drawn_to.tolist()           # the arm is drawn to the hips
        ([2, 3], [0, 2])
    """
    parents, offsets, moving = _skeleton_parts(skeleton, offsets, where="drawn_links")
    real = None
    if seed is not None:
        real = np.asarray(seed, dtype=float)
        if real.ndim == 2 and real.shape[1] == 3 * parents.size:
            real = to_joints(real, parents.size)
        if real.ndim != 3 or real.shape[1:] != (parents.size, 3):
            raise ValueError(f"drawn_links: seed: expected (F, {parents.size}, 3) or "
                             f"(F, {3 * parents.size}) frames, found shape {np.shape(seed)}")
    if rtol is None:
        rtol = 0.02 if moving is not None else 0.5
    return _links(parents, offsets, moving, real, rtol=rtol)


def ground_height(positions: Any, up: str = "y", *, joints: Any = None, q: float = 5.0) -> float:
    """Height of the floor under a motion, estimated from the feet.

    The lowest joint's height in each frame (the feet or toes, standing or walking), and of
    those the ``q``-th percentile over frames, so a jump or a stray frame does not lift it.

    Args:
        positions: (F, J, 3) joint positions (or (J, 3) for one frame).
        up: the vertical axis, ``"x"``, ``"y"`` or ``"z"``.
        joints: the joints to consider (e.g. those drawn); default all.
        q: the percentile over frames, 0-100.

    Returns:
        The floor's height on the ``up`` axis, in the positions' units.

    Example:
        >>> pos = np.zeros((4, 2, 3)); pos[:, 1, 1] = 100; pos[:, 0, 1] = [0, 0, 30, 0]  # a hop
        >>> float(ground_height(pos))
        0.0
    """
    if up not in _AXES:
        raise ValueError(f"ground_height: up: expected 'x', 'y' or 'z', found {up!r}")
    pos = np.asarray(positions, dtype=float)
    pos = pos[None] if pos.ndim == 2 else pos
    if pos.ndim != 3 or pos.shape[-1] != 3 or pos.shape[0] == 0:
        raise ValueError(f"ground_height: positions: expected (F, J, 3), found shape {np.shape(positions)}")
    if joints is not None:
        pos = pos[:, np.asarray(joints, dtype=int)]
    return float(np.percentile(pos[..., _AXES[up]].min(axis=1), q))


def _mirror_names(name: str) -> list[str]:
    """The names a left-side joint's right twin may have (Left/Right, L.../R..., l.../r..., ..._L/_R)."""
    out = {name.replace("Left", "Right"), name.replace("left", "right"), name.replace("LEFT", "RIGHT"),
           re.sub(r"(?:(?<=^)|(?<=[:_.\s]))L(?=[A-Z_0-9])", "R", name),
           re.sub(r"(?:(?<=^)|(?<=[:_.\s]))l(?=[a-z])", "r", name),
           re.sub(r"([_.\s])L$", r"\1R", name), re.sub(r"([_.\s])l$", r"\1r", name)}
    out.discard(name)
    return sorted(out)


def _facing_frame(ref: np.ndarray, names: Sequence[str] | None, up: str) -> np.ndarray:
    """(3, 3) rotation whose columns are the character's left, up and facing directions.

    The left direction is the mean of (left joint - right joint) over the frames ``ref`` and
    every left/right pair of joint names, flattened onto the ground. Without names (or pairs)
    it is the first ground axis after ``up``, as the data's axes are.
    """
    u = _AXES[up]
    e_up = np.eye(3)[u]
    left = np.eye(3)[(u + 1) % 3] if u != 1 else np.eye(3)[0]
    if names:
        index = {str(n): j for j, n in enumerate(names)}
        pairs = [(j, index[m]) for j, n in enumerate(map(str, names)) for m in _mirror_names(n)
                 if m in index and index[m] != j]
        if pairs:
            a, b = np.array(pairs).T
            across = (ref[:, a] - ref[:, b]).mean(axis=(0, 1))
            across = across - across @ e_up * e_up
            if np.linalg.norm(across) > 1e-6 * max(float(np.ptp(ref.reshape(-1, 3), 0).max()), 1e-12):
                left = across / np.linalg.norm(across)
    facing = np.cross(left, e_up)
    return np.stack([left, e_up, facing], axis=1)


def _moving_average(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over axis 0 (edges padded with the end values)."""
    if width <= 1 or x.shape[0] < 2:
        return x.copy()
    half = width // 2
    padded = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], half, 0)])
    c = np.cumsum(np.concatenate([np.zeros_like(x[:1]), padded]), axis=0)
    return (c[2 * half + 1:] - c[:-2 * half - 1]) / (2 * half + 1)


def _nice_step(length: float) -> float:
    """A round grid spacing (1, 2 or 5 times a power of ten) near ``length``."""
    k = 10.0 ** np.floor(np.log10(max(length, 1e-12)))
    return float(min((m * k for m in (1, 2, 5, 10)), key=lambda s: abs(np.log(s / length))))


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


class _PaletteLookup:
    """RGB images -> indices of the nearest palette entry, exactly (Pillow's own mapping goes
    through a coarse colour cube: white came out grey). Colours seen before are looked up."""

    def __init__(self, entries: np.ndarray):
        self.entries = np.asarray(entries, dtype=np.int32)
        self.table = np.full(1 << 24, -1, dtype=np.int16)

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        c = rgb.astype(np.int32)
        codes = (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]
        index = self.table[codes]
        missing = index < 0
        if missing.any():
            new = np.unique(codes[missing])
            colours = np.stack([new >> 16, (new >> 8) & 255, new & 255], axis=1)
            d = ((colours[:, None, :] - self.entries[None]) ** 2).sum(-1)
            self.table[new] = d.argmin(1)
            index = self.table[codes]
        return index.astype(np.uint8)


class SkeletonAnimation:
    """A skeleton animation built once and redrawn frame by frame (its artists reused).

    Seed frames are blue, generated frames green. Each view follows the character: the
    ``front`` and ``side`` views (orthographic, at the character's front and its right side:
    its facing over the seed, from its left/right joint names; the data's first ground axis
    without names or with ``face=False``) show a ground plane estimated from the feet
    (:func:`ground_height`) with marks every grid step, and the root's travelled path; the
    ``top`` view shows the root's whole path (dotted), the travelled part solid and the
    character on it, over a floor grid, at the character's scale; ``3d`` is a perspective view
    over the floor grid. Links come from the skeleton and the seed
    frames (:func:`drawn_links`). Frames are shown at the motion's own rate up to ``max_fps``
    (every ``stride``-th frame beyond it, said on the figure), so it plays in real time.

    Args:
        positions: (F, J, 3) or (F, 3J) joint positions, the seed's frames first.
        skeleton: a :class:`motionzoo.bvh.Skeleton` (preferred: its rest offsets choose the
            links), or (J,) parent indices.
        seed_frames: how many leading frames are seed (real; drawn blue).
        fps: frame rate of ``positions``.
        views: any of :data:`VIEWS`, drawn side by side.
        offsets: (J, 3) rest offsets, when ``skeleton`` is bare parents.
        up: the vertical axis of the data (``"y"`` for BVH).
        max_fps: the highest rate shown (GIFs play at most 50 frames per second).
        max_frames: upper bound on the frames shown (None: no bound).
        size: inches per view.
        dpi: resolution.
        title: figure title; the frame counter follows it.
        face: turn the views to the character's facing over the seed (else the data's axes).

    Attributes:
        figure: the matplotlib Figure.
        frames: indices into ``positions`` of the frames shown.
        stride: ``frames`` step; ``rate``: frames shown per second (``fps / stride``).
        note: the Text saying the rate (and the subsampling, if any).
        child, drawn_to: the links drawn (:func:`drawn_links`); ``ground``: the floor height.
        facing: (3, 3) rotation, columns the character's left, up and facing directions in the
            data's axes (the views show ``positions @ facing``).

    Example:
        >>> anim = SkeletonAnimation(motion, skeleton, seed_frames=60, fps=120)   # doctest: +SKIP
        >>> anim.rate, anim.note.get_text()                                       # doctest: +SKIP
        (30.0, '120 fps motion: every 4th frame shown (30 fps)')
        >>> anim.save("walk.gif")                                                 # doctest: +SKIP
    """

    def __init__(self, positions: Any, skeleton: Any, seed_frames: int = 0, fps: float = 30,
                 views: Sequence[str] = ("front", "side", "top"), *, offsets: Any = None,
                 up: str = "y", max_fps: float = 30.0, max_frames: int | None = 2000,
                 size: float = 3.0, dpi: int = 72, title: str | None = None, face: bool = True,
                 path: Any = None):
        parents, offsets, moving = _skeleton_parts(skeleton, offsets)
        views = tuple(views)
        for view in views:
            if view not in VIEWS:
                _view_axes(view, "y")                                  # raises, naming VIEWS
        pos = _animation_positions(positions, parents, path, up=up, views=views, fps=fps,
                                   max_frames=max_frames if max_frames is not None else 1)
        if not max_fps > 0:
            raise ValueError(f"animate_skeleton: max_fps must be > 0, found {max_fps!r}")
        n = pos.shape[0]
        self.positions, self.fps, self.up, self.views, self.title = pos, float(fps), up, views, title
        self.seed_frames = int(np.clip(seed_frames, 0, n))
        # the motion's own rate up to max_fps (a 30.00003 fps take is 30 fps: no stride of 2)
        stride = max(math.ceil(fps / max_fps - 1e-3), 1)
        if max_frames is not None:
            stride = max(stride, math.ceil(n / max_frames))
        self.stride = stride
        self.frames = np.arange(0, n, stride)
        self.rate = self.fps / stride
        real = pos[:self.seed_frames] if self.seed_frames >= 2 else None
        if real is None and offsets is None and moving is None:
            # no skeleton and no seed: links that keep their length in the frames given (loosely:
            # generated bones wobble by a few percent, a translation link by metres)
            self.child, self.drawn_to = _links(parents, None, None, pos, rtol=0.5)
        elif real is None:
            self.child, self.drawn_to = _links(parents, offsets, moving, pos[:min(n, 2 * int(fps) + 2)],
                                               rtol=0.5 if moving is None else 0.05)
        else:
            self.child, self.drawn_to = _links(parents, offsets, moving, real,
                                               rtol=0.02 if moving is not None else 0.5)
        # turn the ground plane so "front" faces the character (the seed's facing, from its
        # left/right joints); then everything below works y-up, facing +z, left at +x
        names = getattr(skeleton, "names", None)
        ref = pos[:self.seed_frames] if self.seed_frames >= 1 else pos[:min(n, 2 * int(fps) + 2)]
        self.facing = _facing_frame(ref, names, up) if face else _facing_frame(ref, None, up)
        self.positions = pos @ self.facing
        self.up = "y"
        self._layout()
        self._build(size, dpi)

    # ------------------------------------------------------------------ geometry
    def _layout(self) -> None:
        pos, u = self.positions, _AXES[self.up]
        body_joints = np.unique(np.concatenate([self.child, self.drawn_to]))
        if body_joints.size == 0:
            body_joints = np.arange(pos.shape[1])
        body = pos[:, body_joints]
        ref = body[:self.seed_frames] if self.seed_frames >= 1 else body
        self.ground = ground_height(ref, self.up)
        tall = np.median(ref[..., u].max(1)) - self.ground
        reach = np.median(np.ptp(ref, axis=1).max(-1))
        self.height = max(float(tall), float(reach), 1e-9)
        g = [a for a in range(3) if a != u]                            # the ground axes
        self.root = int(body_joints.min())        # the drawn tree's top joint (Hips), the path traced
        self.path = pos[:, self.root]                                  # (F, 3)
        smooth = _moving_average(self.path, max(int(round(0.5 * self.fps)), 1))
        self.center = smooth
        H, ground = self.height, self.ground
        top_height = float(np.clip(body[..., u].max(), ground + 1.1 * H, ground + 2.5 * H))
        self.vlim = (ground - 0.12 * H, top_height + 0.06 * H)
        self.half_side = (self.vlim[1] - self.vlim[0]) / 2
        self.half_top = 0.85 * H
        self.step = _nice_step(H / 2)
        lo = pos[..., g].reshape(-1, 2).min(0) - 2 * H
        hi = pos[..., g].reshape(-1, 2).max(0) + 2 * H
        self._ground_box = {a: (lo[i], hi[i]) for i, a in enumerate(g)}

    def _grid_values(self, axis: int, lo: float | None = None, hi: float | None = None) -> np.ndarray:
        a, b = self._ground_box[axis] if lo is None else (lo, hi)
        return np.arange(np.floor(a / self.step), np.ceil(b / self.step) + 1) * self.step

    # ------------------------------------------------------------------ figure
    def _build(self, size: float, dpi: int) -> None:
        k = len(self.views)
        fig = _figure(figsize=(size * k, size + 0.55), dpi=dpi)
        fig.subplots_adjust(left=0.01, right=0.99, bottom=0.09, top=0.84, wspace=0.04)
        self.figure = fig
        self._views = [self._view_3d(fig, k, i) if view == "3d" else self._view_2d(fig, k, i, view)
                       for i, view in enumerate(self.views)]
        self.label = fig.suptitle("", fontsize=10)
        # blitting: the frame (axes, titles, note) is drawn once, then per frame only what moves
        self._blit = "3d" not in self.views
        self._background = None
        if self._blit:
            for view in self._views:
                for artist in view["moving"]:
                    artist.set_animated(True)
            self.label.set_animated(True)
        if self.stride > 1:
            note = (f"{self.fps:.4g} fps motion: every {_ordinal(self.stride)} frame shown "
                    f"({self.rate:.3g} fps)")
        else:
            note = f"{self.fps:.4g} fps, every frame shown"
        self.note = fig.text(0.01, 0.015, note + f"  |  grid {self.step:g} units", fontsize=7,
                             color="0.35")

    def _view_2d(self, fig: Figure, k: int, i: int, view: str) -> dict:
        h, v = _view_axes(view, self.up)
        ax = fig.add_subplot(1, k, i + 1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([]), ax.set_yticks([])
        ax.set_title(view, fontsize=9, pad=2)
        ground_axes = self._ground_box
        if view == "top":
            rows = self._grid_values(v)
            cols = self._grid_values(h)
            (h0, h1), (v0, v1) = ground_axes[h], ground_axes[v]
            grid = [[(x, v0), (x, v1)] for x in cols] + [[(h0, y), (h1, y)] for y in rows]
            moving = [ax.add_collection(LineCollection(grid, colors="0.88", linewidths=0.8, zorder=0)),
                      ax.plot(self.path[:, h], self.path[:, v], ":", color="0.6", lw=1, zorder=1)[0]]
            if np.cross(np.eye(3)[h], np.eye(3)[v])[_AXES[self.up]] < 0:
                ax.invert_yaxis()   # seen from above, not mirrored (y-up: z points down the screen)
        else:
            g0, g1 = ground_axes[h]
            ax.axhspan(self.ground - 50 * self.height, self.ground, color="0.93", lw=0, zorder=0)
            ax.axhline(self.ground, color="0.55", lw=1, zorder=1)
            marks = [[(x, self.ground), (x, self.ground - 0.07 * self.height)]
                     for x in self._grid_values(h, g0, g1)]
            moving = [ax.add_collection(LineCollection(marks, colors="0.55", linewidths=1, zorder=1))]
            ax.set_ylim(*self.vlim)
        seed_path, = ax.plot([], [], color=SEED_COLOR, lw=1, alpha=0.6, zorder=2)
        gen_path, = ax.plot([], [], color=GENERATED_COLOR, lw=1, alpha=0.6, zorder=2)
        bones = LineCollection([], linewidths=2, colors=SEED_COLOR, zorder=3, capstyle="round")
        ax.add_collection(bones)
        return {"kind": view, "ax": ax, "hv": (h, v), "bones": bones, "paths": (seed_path, gen_path),
                "moving": moving + [seed_path, gen_path, bones]}

    def _view_3d(self, fig: Figure, k: int, i: int) -> dict:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        ax = fig.add_subplot(1, k, i + 1, projection="3d")
        u = _AXES[self.up]
        # matplotlib's 3-D z is up; (u+1, u+2, u) keeps the data's handedness (y up: X=z, Y=x, Z=y)
        order = [(u + 1) % 3, (u + 2) % 3, u]
        ax.set_proj_type("persp", focal_length=0.4)
        ax.set_box_aspect((1, 1, 1), zoom=1.35)   # equal ranges below: the same scale on every axis
        ax.view_init(elev=12, azim=30)
        ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])
        ax.set_axis_off()
        ax.set_title("3d", fontsize=9, pad=2)
        grid = Line3DCollection([], colors="0.8", linewidths=0.7, axlim_clip=True)
        ax.add_collection3d(grid, autolim=False)
        seed_path, = ax.plot([], [], [], color=SEED_COLOR, lw=1, alpha=0.6, axlim_clip=True)
        gen_path, = ax.plot([], [], [], color=GENERATED_COLOR, lw=1, alpha=0.6, axlim_clip=True)
        bones = Line3DCollection([], colors=SEED_COLOR, linewidths=2)
        ax.add_collection3d(bones, autolim=False)
        return {"kind": "3d", "ax": ax, "order": order, "bones": bones, "grid": grid,
                "paths": (seed_path, gen_path)}

    # ------------------------------------------------------------------ frames
    def draw(self, f: int) -> None:
        """Update every view to frame ``f`` of the positions (no rendering)."""
        f = int(f)
        seed = f < self.seed_frames
        color = SEED_COLOR if seed else GENERATED_COLOR
        segments = np.stack([self.positions[f, self.child], self.positions[f, self.drawn_to]], axis=1)
        split = min(f + 1, self.seed_frames)                 # seed part of the travelled path
        travelled = (self.path[:split], self.path[max(self.seed_frames - 1, 0):f + 1] if not seed
                     else self.path[:0])
        c = self.center[f]
        for view in self._views:
            bones, ax = view["bones"], view["ax"]
            bones.set_color(color)
            if view["kind"] == "3d":
                order = view["order"]
                bones.set_segments(segments[:, :, order])
                half = 0.6 * self.height
                x0, y0 = c[order[0]], c[order[1]]
                ax.set_xlim(x0 - half, x0 + half)
                ax.set_ylim(y0 - half, y0 + half)
                ax.set_zlim(self.ground, self.ground + 2 * half)
                gx = self._grid_values(order[0], x0 - half, x0 + half)
                gy = self._grid_values(order[1], y0 - half, y0 + half)
                z = self.ground
                view["grid"].set_segments(
                    [[(x, y0 - half, z), (x, y0 + half, z)] for x in gx]
                    + [[(x0 - half, y, z), (x0 + half, y, z)] for y in gy])
                for line, part in zip(view["paths"], travelled):
                    line.set_data_3d(part[:, order[0]], part[:, order[1]], np.full(len(part), z))
            else:
                h, v = view["hv"]
                bones.set_segments(segments[:, :, [h, v]])
                for line, part in zip(view["paths"], travelled):
                    line.set_data(part[:, h], part[:, v])
                if view["kind"] == "top":
                    half = self.half_top
                    ax.set_xlim(c[h] - half, c[h] + half)
                    ends = (c[v] + half, c[v] - half) if ax.yaxis_inverted() else (c[v] - half, c[v] + half)
                    ax.set_ylim(*ends)
                else:
                    ax.set_xlim(c[h] - self.half_side, c[h] + self.half_side)
        state = "seed" if seed else "generated"
        self.label.set_text(f"{self.title + '   ' if self.title else ''}frame {f + 1}/{len(self.positions)}"
                            f"  {f / self.fps:.2f} s  ({state})")
        self.label.set_color(color)

    def render(self, f: int) -> np.ndarray:
        """Frame ``f`` drawn: an (H, W, 3) uint8 RGB image."""
        self.draw(f)
        canvas = self.figure.canvas
        if not self._blit:
            canvas.draw()
        else:
            if self._background is None:
                canvas.draw()                             # everything that stays, once
                self._background = canvas.copy_from_bbox(self.figure.bbox)
            else:
                canvas.restore_region(self._background)
            for view in self._views:
                for artist in view["moving"]:
                    view["ax"].draw_artist(artist)
            self.figure.draw_artist(self.label)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def durations_ms(self) -> np.ndarray:
        """How long each shown frame lasts in a GIF (ms, whole hundredths): real time overall,
        the rounding spread over the frames rather than accumulated."""
        ends = np.round(100.0 * np.arange(len(self.frames) + 1) * self.stride / self.fps)
        return (10 * np.maximum(np.diff(ends), 2)).astype(int)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the animation: a ``.gif`` (Pillow), or a ``.mp4`` (H.264 through
        ``imageio-ffmpeg``: ``pip install motionzoo[video]``). Written whole or not at all."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in VIDEO_FORMATS:
            raise ValueError(f"animate_skeleton: {path}: expected a .gif or .mp4 file, found "
                             f"{suffix or 'no extension'!r}")
        if suffix == ".gif" and self.rate > _GIF_MAX_FPS + 1e-6:
            raise ValueError(f"animate_skeleton: a GIF plays at most {_GIF_MAX_FPS:g} frames per "
                             f"second; found {self.rate:.3g} (lower max_fps)")
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path, suffix=suffix) as tmp:
            (self._save_mp4 if suffix == ".mp4" else self._save_gif)(tmp)
        return path

    def _save_gif(self, tmp: Path) -> None:
        from PIL import Image

        first = self.render(self.frames[0])
        sample = [first]
        later = self.frames[self.frames >= self.seed_frames]
        if later.size and later[0] != self.frames[0]:
            sample.append(self.render(later[0]))          # the generated colour in the palette too
        palette = Image.fromarray(np.concatenate(sample)).quantize(
            255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        entries = np.array(palette.getpalette()[:3 * 255], dtype=int).reshape(-1, 3)
        entries[np.abs(entries - 255).sum(1).argmin()] = 255      # the background stays white
        lut = _PaletteLookup(entries)
        images = []
        for i, f in enumerate(self.frames):
            image = Image.fromarray(lut(self.render(f) if i else first), mode="P")
            image.putpalette(entries.astype(np.uint8).reshape(-1).tolist())
            images.append(image)
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], loop=0,
                       duration=self.durations_ms().tolist(), disposal=1, optimize=False)

    def _save_mp4(self, tmp: Path) -> None:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise ValueError("animate_skeleton: writing .mp4 needs imageio-ffmpeg: pip install "
                             "'motionzoo[video]' (or write a .gif)") from None
        first = self.render(self.frames[0])
        h, w = first.shape[:2]
        H, W = h + h % 2, w + w % 2                        # H.264 (yuv420p) needs even sizes
        writer = imageio_ffmpeg.write_frames(str(tmp), (W, H), fps=self.rate, codec="libx264",
                                             pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                             macro_block_size=1, quality=7, ffmpeg_log_level="error")
        writer.send(None)
        frame = np.full((H, W, 3), 255, dtype=np.uint8)
        try:
            for i, f in enumerate(self.frames):
                frame[:h, :w] = first if i == 0 else self.render(f)
                writer.send(frame)
        finally:
            writer.close()


def _animation_positions(positions: Any, parents: np.ndarray, path: Any, *, up: str,
                         views: Sequence[str], fps: float, max_frames: int) -> np.ndarray:
    """animate_skeleton's arguments checked; the positions as float (F, J, 3)."""
    J = parents.size
    pos = np.asarray(positions, dtype=float)
    if pos.ndim == 2 and pos.shape[1] == 3 * J:
        pos = to_joints(pos, J)
    if pos.ndim != 3 or pos.shape[1:] != (J, 3) or pos.shape[0] == 0:
        raise ValueError(
            f"animate_skeleton: positions: expected (F, {J}, 3) or (F, {3 * J}) with F >= 1 for {J} "
            f"joints, found shape {np.shape(positions)}")
    if not np.isfinite(pos).all():
        raise ValueError(f"animate_skeleton: positions contain NaN or infinity (first at frame "
                         f"{int(np.argwhere(~np.isfinite(pos))[0][0])}); not writing {path}")
    if up not in _AXES:
        raise ValueError(f"animate_skeleton: up: expected 'x', 'y' or 'z', found {up!r}")
    if not views:
        raise ValueError("animate_skeleton: views: expected at least one view")
    if not fps > 0 or max_frames < 1:
        raise ValueError(f"animate_skeleton: fps must be > 0 and max_frames >= 1, "
                         f"found {fps!r}, {max_frames!r}")
    return pos


def animate_skeleton(positions: np.ndarray, parents: Any, path: str | os.PathLike,
                     seed_frames: int = 0, fps: float = 30, views: Sequence[str] = ("front", "side", "top"),
                     *, offsets: Any = None, up: str = "y", max_fps: float = 30.0,
                     max_frames: int | None = 2000, size: float = 3.0, dpi: int = 72,
                     title: str | None = None, face: bool = True) -> Path:
    """Animate a skeleton to a GIF or MP4: seed frames in blue, generated frames in green.

    See :class:`SkeletonAnimation` for what the views show. The links drawn come from the
    skeleton's rest offsets and the seed frames (:func:`drawn_links`), never from generated
    frames: zero-length links (CMU) are drawn through, translation links (Bandai-Namco's
    ``joint_Root`` -> ``Hips``) left out. Frames play at the motion's own rate up to
    ``max_fps`` (30); beyond it every ``stride``-th frame is shown, each lasting
    ``stride / fps`` seconds, and the figure says so.

    Args:
        positions: (F, J, 3) or (F, 3J) joint positions, the seed's frames first.
        parents: the :class:`motionzoo.bvh.Skeleton` (preferred), or (J,) parent indices (-1 for
            a root; then rest lengths come from ``offsets`` or the seed frames).
        path: the file written: ``.gif``, or ``.mp4`` with the ``[video]`` extra (imageio-ffmpeg).
        seed_frames: how many leading frames are seed (drawn blue); the rest are generated (green).
        fps: frame rate of ``positions``.
        views: any of ``"front"``, ``"side"``, ``"top"`` (orthographic projections) and ``"3d"``
            (perspective), drawn side by side.
        offsets: (J, 3) rest offsets, when ``parents`` are bare indices.
        up: the vertical axis of the data (``"y"`` for BVH).
        max_fps: the highest frame rate shown (a GIF plays at most 50).
        max_frames: upper bound on the frames shown (None: no bound).
        size: inches per view.
        dpi: resolution.
        title: figure title; the frame counter follows it.
        face: turn the views to the character's facing over the seed (else the data's axes).

    Returns:
        The path written. It has ``len(range(0, F, stride))`` frames.

    Example:
        >>> animate_skeleton(np.concatenate([seed, gen]), skeleton, "walk.gif",
        ...                  seed_frames=len(seed), fps=30)      # doctest: +SKIP
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_FORMATS:
        raise ValueError(f"animate_skeleton: {path}: expected a .gif or .mp4 file, found "
                         f"{path.suffix.lower() or 'no extension'!r}")
    anim = SkeletonAnimation(positions, parents, seed_frames, fps, views, offsets=offsets, up=up,
                             max_fps=min(max_fps, _GIF_MAX_FPS) if path.suffix.lower() == ".gif" else max_fps,
                             max_frames=max_frames, size=size, dpi=dpi, title=title, face=face,
                             path=path)
    return anim.save(path)


def plot_pose_strip(rows: Mapping[str, tuple[np.ndarray, Any, int]],
                    path: str | os.PathLike | None = None, *, columns: int = 6, up: str = "y",
                    view: str = "front", fps: float | None = None) -> Figure:
    """Poses of several generations side by side: one row per motion, ``columns`` frames each.

    The first column is the last seed frame (blue), the others are spread evenly over the
    generated frames (green), so a frozen, drifting or collapsing generation shows at a glance.
    Each cell follows the character over a ground line estimated from the feet. The links come
    from the skeleton and the seed frames (:func:`drawn_links`), as in :func:`animate_skeleton`.

    Args:
        rows: ``name -> (positions (F, J, 3) or (F, 3J), skeleton or parents (J,), seed_frames)``;
            a :class:`motionzoo.bvh.Skeleton` (preferred) gives the rest offsets.
        path: PNG to write (optional).
        columns: frames shown per row (>= 2).
        up: the vertical axis of the data.
        view: ``"front"`` or ``"side"``.
        fps: frame rate, to label the columns in seconds (frames otherwise).

    Example:
        >>> plot_pose_strip({"demo": (motion, parents, 60)}, "strip.png")     # doctest: +SKIP
    """
    if columns < 2 or not rows:
        raise ValueError(f"plot_pose_strip: expected at least one row and columns >= 2, found "
                         f"{len(rows)} row(s) and columns={columns}")
    h, v = _view_axes(view, up)
    fig = _figure(figsize=(1.6 * columns, 2.2 * len(rows)))
    for r, (name, (positions, skeleton, seed_frames)) in enumerate(rows.items()):
        parents, offsets, moving = _skeleton_parts(skeleton, where="plot_pose_strip")
        pos = np.asarray(positions, dtype=float).reshape(len(positions), parents.size, 3)
        n, seed_frames = pos.shape[0], int(np.clip(seed_frames, 1, pos.shape[0]))
        if not np.isfinite(pos).all():
            raise ValueError(f"plot_pose_strip: row {name!r} contains NaN or infinity")
        shown = np.unique(np.r_[seed_frames - 1, np.linspace(seed_frames, n - 1, columns - 1).round()]
                          .astype(int).clip(0, n - 1))
        if seed_frames >= 2:
            child, drawn_to = _links(parents, offsets, moving, pos[:seed_frames],
                                     rtol=0.02 if moving is not None else 0.5)
        else:
            child, drawn_to = _links(parents, offsets, moving, pos, rtol=0.5)
        body = pos[:, np.unique(np.concatenate([child, drawn_to]))]
        ground = ground_height(body[:seed_frames], up)
        lo, hi = min(body[..., v].min(), ground), body[..., v].max()
        half = 0.6 * max(float((body.max(1) - body.min(1)).max()), 1e-9)
        for c, f in enumerate(shown):
            ax = fig.add_subplot(len(rows), columns, r * columns + c + 1)
            segments = np.stack([pos[f, child], pos[f, drawn_to]], axis=1)[:, :, [h, v]]
            color = SEED_COLOR if f < seed_frames else GENERATED_COLOR
            ax.axhline(ground, color="0.6", lw=0.8)
            ax.add_collection(LineCollection(segments, linewidths=1.6, colors=color))
            mid = (body[f, :, h].max() + body[f, :, h].min()) / 2
            ax.set_xlim(mid - half, mid + half)
            ax.set_ylim(min(lo, (lo + hi) / 2 - half), max(hi, (lo + hi) / 2 + half))
            ax.set_aspect("equal")
            ax.set_xticks([]), ax.set_yticks([])
            after = f - seed_frames + 1
            when = "seed" if f < seed_frames else (f"+{after / fps:.2f} s" if fps else f"+{after}")
            ax.set_title(when, fontsize=8, color=color)
            if c == 0:
                ax.set_ylabel(name, fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
