"""The joint hierarchy of a BVH file: names, parents, offsets, channels, end sites."""
from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["Skeleton", "CHANNEL_NAMES"]

#: The six BVH channel names (matched case-insensitively; stored as the file writes them).
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CANON = {name.lower(): name for name in CHANNEL_NAMES}


def _channel_kind(name: str) -> tuple[str, int]:
    """('position' | 'rotation', axis index) of a channel name, ValueError if unknown."""
    canon = _CANON.get(str(name).lower())
    if canon is None:
        raise ValueError(
            f"unknown channel name {name!r}; expected one of {', '.join(CHANNEL_NAMES)}")
    return canon[1:], "XYZ".index(canon[0])


class Skeleton:
    """A BVH joint hierarchy.

    Joints are kept in file order, so parents always precede children.

    Args:
        names: joint names (ROOT and JOINT entries, End Sites excluded), in file order.
        parents: parent index per joint, -1 for a root.
        offsets: (J, 3) OFFSET of each joint relative to its parent.
        channels: per joint, the tuple of channel names as the file writes them, e.g.
            ``("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")``.
        end_sites: joint index -> (3,) offset of the End Site under that joint.

    Example:
        >>> sk = Skeleton(["hip", "knee"], [-1, 0], [[0, 0, 0], [0, -40, 0]],
        ...               [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
        ...                 "Yrotation"), ("Zrotation", "Xrotation", "Yrotation")],
        ...               end_sites={1: [0, -45, 0]})
        >>> sk.n_joints, sk.n_channels, sk.bone_lengths().tolist()
        (2, 9, [0.0, 40.0])
    """

    def __init__(
        self,
        names: Sequence[str],
        parents: Sequence[int] | np.ndarray,
        offsets: Sequence[Sequence[float]] | np.ndarray,
        channels: Sequence[Sequence[str]],
        end_sites: dict[int, Sequence[float] | np.ndarray] | None = None,
    ) -> None:
        self.names: list[str] = [str(n) for n in names]
        self.parents: np.ndarray = np.asarray(parents, dtype=np.int64).reshape(-1)
        self.offsets: np.ndarray = np.asarray(offsets, dtype=np.float64).reshape(-1, 3) \
            if len(self.names) else np.zeros((0, 3))
        self.channels: list[tuple[str, ...]] = [tuple(str(c) for c in ch) for ch in channels]
        self.end_sites: dict[int, np.ndarray] = {
            int(j): np.asarray(off, dtype=np.float64).reshape(3)
            for j, off in sorted((end_sites or {}).items())}
        self._validate()
        self._layout: dict[str, np.ndarray] | None = None

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        J = len(self.names)
        for what, n in (("parents", self.parents.shape[0]), ("offsets", self.offsets.shape[0]),
                        ("channels", len(self.channels))):
            if n != J:
                raise ValueError(f"Skeleton: {what} has {n} entries, expected one per joint ({J})")
        seen: dict[str, int] = {}
        for j, name in enumerate(self.names):
            if name in seen:
                raise ValueError(f"Skeleton: duplicate joint name {name!r} (joints {seen[name]} "
                                 f"and {j})")
            seen[name] = j
            p = int(self.parents[j])
            if not -1 <= p < j:
                raise ValueError(f"Skeleton: joint {j} ({name!r}) has parent {p}; expected -1 "
                                 f"or an earlier joint (parents must precede children)")
            kinds: set[tuple[str, int]] = set()
            for ch in self.channels[j]:
                kind = _channel_kind(ch)
                if kind in kinds:
                    raise ValueError(f"Skeleton: joint {name!r} lists channel {ch!r} twice")
                kinds.add(kind)
        if not np.all(np.isfinite(self.offsets)):
            raise ValueError("Skeleton: offsets must be finite")
        for j, off in self.end_sites.items():
            if not 0 <= j < J:
                raise ValueError(f"Skeleton: end site attached to joint {j}, which does not exist")
            if not np.all(np.isfinite(off)):
                raise ValueError(f"Skeleton: end site offset of joint {self.names[j]!r} is not "
                                 f"finite")

    # ------------------------------------------------------------------ properties
    @property
    def n_joints(self) -> int:
        """Number of joints (End Sites excluded)."""
        return len(self.names)

    @property
    def n_channels(self) -> int:
        """Total number of channels, i.e. values per motion row."""
        return sum(len(ch) for ch in self.channels)

    @property
    def channel_offsets(self) -> np.ndarray:
        """(J + 1,) first motion column of each joint; the last entry is `n_channels`."""
        return np.concatenate([[0], np.cumsum([len(ch) for ch in self.channels])]).astype(int)

    @property
    def rotation_orders(self) -> list[str]:
        """Per joint, the axes of its rotation channels in CHANNELS order, e.g. ``"ZXY"``."""
        return ["".join(c[0].upper() for c in ch if _channel_kind(c)[0] == "rotation")
                for ch in self.channels]

    def layout(self) -> dict[str, np.ndarray]:
        """Column indices for forward kinematics (cached).

        Returns:
            dict with ``rot_index`` (J, 3): column of the angle about each axis of the
            joint's rotation order (-1 for a missing axis, angle 0); ``rot_perm`` (J, 3):
            axis indices of that order (missing axes appended in X, Y, Z order); and
            ``pos_index`` (J, 3): column of the X, Y, Z position channel (-1 if absent).
        """
        if self._layout is None:
            J = self.n_joints
            rot_index = np.full((J, 3), -1, dtype=np.intp)
            rot_perm = np.zeros((J, 3), dtype=np.intp)
            pos_index = np.full((J, 3), -1, dtype=np.intp)
            col = 0
            for j, chans in enumerate(self.channels):
                axes: list[int] = []
                cols: list[int] = []
                for ch in chans:
                    kind, axis = _channel_kind(ch)
                    if kind == "position":
                        pos_index[j, axis] = col
                    else:
                        axes.append(axis)
                        cols.append(col)
                    col += 1
                # a missing axis has angle 0, so appending it anywhere leaves R unchanged
                for axis in range(3):
                    if axis not in axes:
                        axes.append(axis)
                        cols.append(-1)
                rot_perm[j] = axes
                rot_index[j] = cols
            self._layout = {"rot_index": rot_index, "rot_perm": rot_perm, "pos_index": pos_index}
        return self._layout

    # ------------------------------------------------------------------ queries
    def index(self, name: str) -> int:
        """Index of the joint called ``name``.

        Raises:
            KeyError: no joint has that name (the message lists the names).
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r}; joints are {self.names}") from None

    def children(self, j: int) -> list[int]:
        """Indices of the joints whose parent is joint ``j``, in file order."""
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def bone_lengths(self) -> np.ndarray:
        """(J,) length of each joint's OFFSET (0 for roots)."""
        lengths = np.linalg.norm(self.offsets, axis=1)
        lengths[self.parents < 0] = 0.0
        return lengths

    def subset(self, names: Iterable[str], *, keep_order: bool = False) -> "Skeleton":
        """The skeleton restricted to some joints, e.g. to drop fingers.

        Joints keep their file order (or the order of ``names`` with ``keep_order``). A kept
        joint whose parent is dropped is attached to its nearest kept ancestor, with the offsets
        along the dropped chain summed (exact in the rest pose; under motion the dropped joints'
        rotations are lost, so subset whole branches, such as all fingers, when positions must
        stay exact). End sites of kept joints are kept.

        Args:
            names: joint names to keep (any order); unknown names raise KeyError.
            keep_order: list the joints in the order of ``names`` (the order of position
                columns taken in that order); every parent must come before its children there,
                else ValueError.

        Returns:
            a new Skeleton.

        Example:
            >>> sk = Skeleton(["a", "b", "c"], [-1, 0, 0], np.zeros((3, 3)), [[]] * 3)
            >>> sk.subset(["c", "a"]).names, sk.subset(["a", "c", "b"], keep_order=True).names
            (['a', 'c'], ['a', 'c', 'b'])
        """
        if keep_order:
            keep = list(dict.fromkeys(self.index(n) for n in names))
        else:
            keep = sorted({self.index(n) for n in names})
        keep_set = set(keep)
        new_index = {old: new for new, old in enumerate(keep)}
        parents, offsets = [], []
        for j in keep:
            off = self.offsets[j].copy()
            p = int(self.parents[j])
            while p >= 0 and p not in keep_set:
                off += self.offsets[p]
                p = int(self.parents[p])
            parents.append(new_index[p] if p >= 0 else -1)
            offsets.append(off)
        return Skeleton([self.names[j] for j in keep], parents,
                        np.array(offsets).reshape(-1, 3), [self.channels[j] for j in keep],
                        {new_index[j]: off for j, off in self.end_sites.items() if j in keep_set})

    def channel_columns(self, joints: Iterable[int]) -> np.ndarray:
        """Motion columns that belong to the given joint indices, in file order."""
        starts = self.channel_offsets
        return np.concatenate([np.arange(starts[j], starts[j + 1]) for j in sorted(joints)]
                              or [np.zeros(0, int)]).astype(int)

    # ------------------------------------------------------------------ protocol
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Skeleton):
            return NotImplemented
        return (self.names == other.names and np.array_equal(self.parents, other.parents)
                and np.array_equal(self.offsets, other.offsets)
                and self.channels == other.channels
                and self.end_sites.keys() == other.end_sites.keys()
                and all(np.array_equal(v, other.end_sites[k]) for k, v in self.end_sites.items()))

    __hash__ = None  # mutable arrays inside

    def isclose(self, other: "Skeleton", atol: float = 1e-6) -> bool:
        """Like ``==`` but offsets may differ by ``atol`` (e.g. after a write/read trip)."""
        return (self.names == other.names and np.array_equal(self.parents, other.parents)
                and self.channels == other.channels
                and np.allclose(self.offsets, other.offsets, rtol=0, atol=atol)
                and self.end_sites.keys() == other.end_sites.keys()
                and all(np.allclose(v, other.end_sites[k], rtol=0, atol=atol)
                        for k, v in self.end_sites.items()))

    def __repr__(self) -> str:
        return (f"Skeleton(n_joints={self.n_joints}, n_channels={self.n_channels}, "
                f"root={self.names[0] if self.names else None!r}, "
                f"end_sites={len(self.end_sites)})")

    def get_config(self) -> dict[str, Any]:
        """JSON-serialisable description; `from_config` rebuilds an equal Skeleton."""
        return {"names": list(self.names), "parents": self.parents.tolist(),
                "offsets": self.offsets.tolist(), "channels": [list(c) for c in self.channels],
                "end_sites": {str(j): v.tolist() for j, v in self.end_sites.items()}}

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> "Skeleton":
        """Inverse of `get_config`."""
        return cls(config["names"], config["parents"], config["offsets"], config["channels"],
                   {int(j): v for j, v in config.get("end_sites", {}).items()})
