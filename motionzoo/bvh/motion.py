"""A skeleton plus its per-frame channel values, and their world positions."""
from __future__ import annotations

from typing import Iterable

import numpy as np

from motionzoo.bvh.kinematics import forward_kinematics
from motionzoo.bvh.skeleton import Skeleton

__all__ = ["Motion", "POSITION_CHANNEL_MODES"]

#: How position channels combine with a joint's OFFSET (see `Motion`).
POSITION_CHANNEL_MODES = ("replace", "add")


class Motion:
    """A BVH motion: a `Skeleton`, one row of channel values per frame, and the frame time.

    Args:
        skeleton: the joint hierarchy.
        channels: (F, C) raw channel values in file column order (C = skeleton.n_channels);
            rotations in degrees.
        frame_time: seconds per frame (> 0).
        position_channels: ``"replace"`` (default; as Blender and MotionBuilder read BVH):
            a joint's position channels are its local translation and replace its OFFSET
            (per axis). ``"add"``: they are displacements added to the OFFSET, as some
            exporters (Character Creator / iClone) write them.

    Example:
        >>> import numpy as np
        >>> sk = Skeleton(["root", "tip"], [-1, 0], [[0, 0, 0], [0, 10, 0]],
        ...               [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
        ...                 "Yrotation"), ("Zrotation", "Xrotation", "Yrotation")])
        >>> m = Motion(sk, np.array([[1, 2, 3, 90, 0, 0, 0, 0, 0]]), 1 / 30)
        >>> np.round(m.positions()[0], 6).tolist()
        [[1.0, 2.0, 3.0], [-9.0, 2.0, 3.0]]
    """

    def __init__(self, skeleton: Skeleton, channels: np.ndarray, frame_time: float, *,
                 position_channels: str = "replace") -> None:
        if not isinstance(skeleton, Skeleton):
            raise TypeError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
        channels = np.asarray(channels, dtype=np.float64)
        if channels.ndim != 2 or channels.shape[1] != skeleton.n_channels:
            raise ValueError(f"channels must have shape (frames, {skeleton.n_channels}) for this "
                             f"skeleton, got {channels.shape}")
        frame_time = float(frame_time)
        if not np.isfinite(frame_time) or frame_time <= 0:
            raise ValueError(f"frame_time must be a positive number of seconds, got {frame_time}")
        if position_channels not in POSITION_CHANNEL_MODES:
            raise ValueError(f"position_channels must be one of {POSITION_CHANNEL_MODES}, got "
                             f"{position_channels!r}")
        self.skeleton = skeleton
        self.channels = channels
        self.frame_time = frame_time
        self.position_channels = position_channels

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.channels.shape[0])

    def positions(self, scale: float = 1.0, include_end_sites: bool = False) -> np.ndarray:
        """World positions of every joint in every frame, by forward kinematics.

        Args:
            scale: factor applied to the positions (e.g. to convert units).
            include_end_sites: also return the End Sites, appended after the joints in file
                order of their parent joints (``sorted(skeleton.end_sites)``).

        Returns:
            float64 array (F, J, 3), or (F, J + len(end_sites), 3).
        """
        sk = self.skeleton
        lay = sk.layout()
        out = forward_kinematics(sk.parents, sk.offsets, lay["rot_index"], lay["rot_perm"],
                                 lay["pos_index"], self.channels,
                                 add_positions=self.position_channels == "add",
                                 end_sites=sk.end_sites if include_end_sites else None)
        if scale != 1.0:
            out *= scale
        return out

    def subset(self, names: Iterable[str]) -> "Motion":
        """The motion of some joints only (see `Skeleton.subset`), channels sliced to match."""
        sk = self.skeleton
        keep = sorted({sk.index(n) for n in names})
        return Motion(sk.subset([sk.names[j] for j in keep]),
                      self.channels[:, sk.channel_columns(keep)], self.frame_time,
                      position_channels=self.position_channels)

    def __len__(self) -> int:
        return self.n_frames

    def __getitem__(self, frames: slice) -> "Motion":
        """Some frames of the motion, e.g. a seed clip: ``motion[120:360]``; a step keeps every
        k-th frame at k times the frame time (``motion[::4]``: 120 fps to 30).

        Example:
            >>> sk = Skeleton(["root"], [-1], [[0, 0, 0]], [("Xposition", "Yposition", "Zposition")])
            >>> m = Motion(sk, np.arange(30.0).reshape(10, 3), 1 / 120)
            >>> m[2:8], round(m[::4].fps, 6), m[::4].channels[:, 0].tolist()
            (Motion(n_frames=6, fps=120, n_joints=1, n_channels=3), 30.0, [0.0, 12.0, 24.0])
        """
        if not isinstance(frames, slice):
            raise TypeError(f"Motion[...] takes a slice of frames (motion[120:360]), found "
                            f"{type(frames).__name__}; positions()[i] gives one frame's joints")
        step = 1 if frames.step is None else int(frames.step)
        if step <= 0:
            raise ValueError(f"Motion[...]: the step must be a positive whole number of frames, "
                             f"found {frames.step}")
        return Motion(self.skeleton, self.channels[frames], self.frame_time * step,
                      position_channels=self.position_channels)

    def __repr__(self) -> str:
        return (f"Motion(n_frames={self.n_frames}, fps={self.fps:.6g}, "
                f"n_joints={self.skeleton.n_joints}, n_channels={self.skeleton.n_channels})")
