"""Writing generated motion: BVH, GIF or NPZ by the file's extension.

Beside :mod:`motionzoo.synthesis` (which generates) rather than inside it, because a GIF needs
:mod:`motionzoo.plots`, which reports evaluations, which generate: this module sits above all
three, so no import goes back down to up.

Example:
    >>> from motionzoo.export import save_generated
    >>> save_generated("walk.gif", motion, fps=30, skeleton=run.skeleton)   # doctest: +SKIP
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from motionzoo.bvh import positions_to_bvh
from motionzoo.metrics import check_scale
from motionzoo.plots import VIDEO_FORMATS, animate_skeleton
from motionzoo.synthesis import save_npz

__all__ = ["GENERATED_FORMATS", "save_generated"]


#: The files :func:`save_generated` writes, by extension.
GENERATED_FORMATS = (".bvh", ".gif", ".mp4", ".npz")


def save_generated(path: str | os.PathLike, positions: np.ndarray, *, fps: float,
                   skeleton: Any = None, seed_frames: int = 0,
                   cm_per_unit: float | None = None, reference: Any = None,
                   views: tuple[str, ...] = ("front", "side", "top"), up: str = "y") -> Path:
    """Write generated positions (F, 3J) in the format ``path``'s extension names.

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
