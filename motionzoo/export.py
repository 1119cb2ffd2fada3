"""Writing generated motion: BVH, GIF or NPZ by the file's extension.

Beside :mod:`motionzoo.synthesis` (which generates) rather than inside it, because a GIF needs
:mod:`motionzoo.plots`, which reports evaluations, which generate: this module sits above all
three, so no import goes back down to up.

Example:
    >>> from motionzoo.export import save_generated
    >>> save_generated("walk.gif", motion, fps=30, skeleton=run.skeleton)   # doctest: +SKIP
"""
from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from motionzoo.bvh import positions_to_bvh
from motionzoo.metrics import check_scale
from motionzoo.plots import VIDEO_FORMATS, animate_skeleton
from motionzoo.synthesis import check_disk_space, save_npz, save_npz_chunks

__all__ = ["GENERATED_FORMATS", "STREAMED_FORMATS", "save_generated", "stream_generated"]


#: The files :func:`save_generated` writes, by extension.
GENERATED_FORMATS = (".bvh", ".gif", ".mp4", ".npz")

#: The files :func:`stream_generated` writes part by part (a drawing needs the whole take).
STREAMED_FORMATS = (".bvh", ".npz")


def save_generated(path: str | os.PathLike, positions: np.ndarray, *, fps: float,
                   skeleton: Any = None, seed_frames: int = 0,
                   cm_per_unit: float | None = None, reference: Any = None,
                   views: tuple[str, ...] = ("front", "side", "top"), up: str = "y") -> Path:
    """Write generated positions (F, 3J) in the format ``path``'s extension names.

    (A take too long to hold in memory: :func:`stream_generated` writes ``.bvh`` / ``.npz`` from
    parts; ``motionzoo generate`` does so for those two.)

    ``.bvh`` fits joint rotations to the positions on ``skeleton`` (``positions_to_bvh``),
    ``.gif`` and ``.mp4`` animate the skeleton (:func:`motionzoo.plots.animate_skeleton`: links
    from the skeleton and the seed, real time at up to 30 fps, the seed frames blue; ``.mp4``
    needs ``pip install motionzoo[video]``), ``.npz``
    keeps the positions exactly (:func:`motionzoo.synthesis.save_npz`, with the skeleton's
    names and parents when given).

    Args:
        path: the file to write: ``.bvh``, ``.gif``, ``.mp4`` or ``.npz``.
        positions: (F, 3J) joint-major positions, seed frames first.
        fps: frames per second of ``positions``.
        skeleton: the ``Skeleton`` the positions belong to; needed for ``.bvh``, ``.gif``, ``.mp4``.
        seed_frames: how many leading frames are seed rather than generated.
        cm_per_unit: centimetres per position unit, recorded in a ``.npz`` when given.
        views: the views of a ``.gif``/``.mp4`` (any of :data:`motionzoo.plots.VIEWS`).
        up: the positions' vertical axis, for a ``.gif``/``.mp4``.
        reference: for ``.bvh``, a ``Motion`` (the seed) whose rotations are kept where the
            positions leave them open and whose rest OFFSET joints that carry their own
            translation get (see :func:`motionzoo.bvh.ik.positions_to_bvh`).

    Returns:
        ``path`` as a ``Path``.

    Raises:
        ValueError: an extension other than .bvh, .gif, .mp4 or .npz, no skeleton for
            .bvh/.gif/.mp4, or .mp4 without imageio-ffmpeg.

    Example:
        >>> import tempfile
        >>> out = Path(tempfile.mkdtemp()) / "walk.npz"
        >>> save_generated(out, np.zeros((10, 6)), fps=30).name
        'walk.npz'
    """
    path = Path(path)
    suffix = path.suffix.lower()
    positions = np.asarray(positions)
    if cm_per_unit is not None:   # refused for every format, before anything is written
        check_scale(cm_per_unit, "save_generated", "cm_per_unit")
    if suffix not in GENERATED_FORMATS:
        raise ValueError(f"{path}: expected a .bvh, .gif, .mp4 or .npz file, found "
                         f"{suffix or 'no extension'!r}")
    if suffix == ".bvh":
        if skeleton is None:
            raise ValueError("this run has no skeleton (trained on arrays); write .npz or .gif "
                             "instead")
        positions_to_bvh(positions, skeleton, path, frame_time=1.0 / fps, reference=reference)
    elif suffix in VIDEO_FORMATS:
        if skeleton is None:
            raise ValueError("this run has no skeleton; write .npz instead")
        animate_skeleton(positions, skeleton, path, seed_frames=seed_frames, fps=fps, views=views,
                         up=up)
    else:
        save_npz(path, positions, fps=fps, joint_names=getattr(skeleton, "names", None),
                 parents=getattr(skeleton, "parents", None), seed_frames=seed_frames,
                 cm_per_unit=cm_per_unit)
    return path


def stream_generated(path: str | os.PathLike, chunks: Iterable[np.ndarray], n_frames: int, *,
                     fps: float, skeleton: Any = None, seed_frames: int = 0,
                     cm_per_unit: float | None = None, reference: Any = None,
                     precision: int = 6) -> Path:
    """:func:`save_generated` for a take that comes in parts (:func:`motionzoo.synthesis.generate_chunks`).

    Writes the same file as :func:`save_generated` on the whole take, holding one part at a time:
    a ``.npz`` through :func:`motionzoo.synthesis.save_npz_chunks`; a ``.bvh`` as its header, then
    each part's motion lines, the rotations solved part by part on the seed's ``reference``
    (Euler angles unwrapped on from the last frame of the part before, so they stay continuous;
    the joints that carry their own translation decided on the first part). ``.gif`` and ``.mp4``
    are drawn from the whole take: use :func:`save_generated`. The file's size is checked against
    the free disk space before anything is generated, and the write is atomic: an exception from
    a part (e.g. Ctrl-C) leaves no file behind.

    Args:
        path: a ``.bvh`` or ``.npz`` file.
        chunks: (k, 3J) joint-major positions per part, in the file's axes, seed frames first.
        n_frames: the frames the parts add up to.
        fps, skeleton, seed_frames, cm_per_unit, reference: as :func:`save_generated`.
        precision: decimals per BVH value.

    Returns:
        ``path`` as a ``Path``.

    Raises:
        ValueError: another extension, no skeleton for ``.bvh``, a file too large for the free
            disk space, non-finite positions, or parts that do not add up to ``n_frames``.

    Example:
        >>> parts = generate_chunks(model, seed, 1_000_000)                       # doctest: +SKIP
        >>> stream_generated("long.bvh", parts, 1_000_000, fps=30, skeleton=sk)   # doctest: +SKIP
    """
    from motionzoo.bvh.ik import _with_reference_rest, positions_to_channels, translation_carriers
    from motionzoo.bvh.writer import write_bvh_chunks

    path = Path(path)
    suffix = path.suffix.lower()
    if cm_per_unit is not None:
        check_scale(cm_per_unit, "save_generated", "cm_per_unit")
    if suffix not in STREAMED_FORMATS:
        raise ValueError(f"{path}: only .bvh and .npz are written in parts, found "
                         f"{suffix or 'no extension'!r} (a drawing needs the whole take: save_generated)")
    if skeleton is None and suffix == ".bvh":
        raise ValueError("this run has no skeleton (trained on arrays); write .npz or .gif instead")
    n_frames = int(n_frames)
    if suffix == ".npz":
        names = getattr(skeleton, "names", None)
        parts = iter(chunks)
        if skeleton is None:     # the joint count from the first part
            first = next(parts, None)
            n_joints = 0 if first is None else int(np.asarray(first).reshape(len(first), -1).shape[1]) // 3
            parts = iter(()) if first is None else itertools.chain([first], parts)
        else:
            n_joints = skeleton.n_joints
        check_disk_space(path, n_frames, 12 * n_joints)
        return save_npz_chunks(path, parts, n_frames, n_joints, fps=fps, joint_names=names,
                               parents=getattr(skeleton, "parents", None), seed_frames=seed_frames,
                               cm_per_unit=cm_per_unit)
    check_disk_space(path, n_frames, int(skeleton.n_channels) * (int(precision) + 7))
    parts = iter(chunks)
    first = next(parts, None)
    pos = None if first is None else np.asarray(first)
    carriers = (translation_carriers(skeleton, pos, reference) if pos is not None or reference is not None
                else [])
    written = skeleton if reference is None else _with_reference_rest(skeleton, reference, carriers)

    def channels():
        at, previous = 0, None
        for part in ([] if first is None else itertools.chain([first], parts)):
            part = np.asarray(part)
            if not np.isfinite(part).all():
                raise ValueError(f"{path}: positions contain NaN or infinity (first at frame "
                                 f"{at + int(np.argwhere(~np.isfinite(part))[0][0])}); not writing it")
            out = positions_to_channels(part, skeleton, reference, first_frame=at, previous=previous,
                                        carriers=carriers)
            at += len(out)
            if len(out):
                previous = out[-1]
            yield out
    write_bvh_chunks(path, written, 1.0 / fps, n_frames, channels(), precision=precision)
    return path
