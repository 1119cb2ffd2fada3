"""Keeping generated skeletons rigid: rigid links and the projection onto bone lengths.

A model that predicts joint positions does not know that bones have fixed lengths; fed back
its own output, small length errors compound. :class:`BoneProjector` moves every joint, from
the root down, to its predicted direction from its (already corrected) parent at the bone's
reference length, so the frame fed back is a valid pose of the same skeleton. The same fit
happens anyway when positions are written as BVH rotations (``positions_to_bvh``); doing it at
every generated frame keeps the feedback loop on the skeleton. Links whose length changes in
the data (Bandai-Namco's static root -> Hips link carries the world translation) are not
bones: they are left as predicted, and their subtree moves with them.

Example:
    >>> import numpy as np, torch
    >>> parents = np.array([-1, 0, 1])
    >>> seed = np.array([[[0, 0, 0], [0, 1, 0], [0, 2, 0.0]]] * 2)     # (T=2, J=3, 3): bones 1, 1
    >>> proj = BoneProjector(parents, seed.reshape(1, 2, 9))
    >>> out = proj(torch.tensor([[0, 0, 0, 0, 3, 0, 1, 3, 0.0]]))      # bone 1 too long
    >>> out.reshape(3, 3).tolist()
    [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from motionzoo.layout import to_features, to_joints


def link_lengths(frames: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(..., F, 3J) -> (..., F, J) length of each joint's link to its parent (0 for roots)."""
    x = np.asarray(frames, dtype=np.float64)
    J = len(parents)
    P = to_joints(x, J)
    par = np.where(parents >= 0, parents, np.arange(J))
    return np.linalg.norm(P - P[..., par, :], axis=-1)


def rigid_mask(frames: np.ndarray, parents: np.ndarray, rtol: float = 1e-3) -> np.ndarray:
    """(J,) True where a joint has a parent and its link length is constant in ``frames``
    (``motionzoo.metrics.rigid_links``: within ``rtol`` of its mean length plus 1e-6 of the
    data's extent)."""
    from motionzoo.metrics import rigid_links

    return rigid_links(np.asarray(frames, dtype=np.float64), np.asarray(parents, dtype=np.int64),
                       rtol=rtol)


class BoneProjector:
    """Projects (B, D) frames onto per-sample bone lengths, in torch, from the root down.

    Args:
        parents: (J,) parent per joint of the position block (-1 for roots), parents first.
        seed: (N, T, >= 3J) raw seed frames whose first 3J values are joint positions; the
            rigid links and their lengths (at the seed's last frame) come from it.
        affine: optional ``(scale, shift)`` (D,) arrays with ``normalised = raw * scale +
            shift``; frames given to :meth:`__call__` are then normalised.
    """

    def __init__(self, parents: Any, seed: np.ndarray, affine: tuple[np.ndarray, np.ndarray] | None = None):
        self.parents = np.asarray(parents, dtype=np.int64)
        J = len(self.parents)
        seed = np.asarray(seed, dtype=np.float64)[..., :3 * J]
        self.rigid = rigid_mask(seed, self.parents)
        self.lengths = link_lengths(seed[:, -1], self.parents)        # (N, J)
        depth = np.zeros(J, dtype=np.int64)
        for j, p in enumerate(self.parents):
            depth[j] = depth[p] + 1 if p >= 0 else 0
        self.levels = [np.flatnonzero(depth == d) for d in range(1, int(depth.max()) + 1)] if J else []
        self.affine = affine
        self._rows = slice(None)

    def select(self, rows: slice) -> "BoneProjector":
        """The projector for a chunk of the samples (generation runs in chunks)."""
        other = object.__new__(BoneProjector)
        other.__dict__.update(self.__dict__)
        other._rows = rows
        return other

    def __call__(self, y: torch.Tensor) -> torch.Tensor:
        J = len(self.parents)
        dev, dt = y.device, y.dtype
        if self.affine is not None:
            scale = torch.as_tensor(self.affine[0], dtype=dt, device=dev)
            shift = torch.as_tensor(self.affine[1], dtype=dt, device=dev)
            raw = (y - shift) / scale
        else:
            raw = y
        P = to_joints(raw[:, :3 * J], J)
        out = P.clone()
        L = torch.as_tensor(self.lengths[self._rows], dtype=dt, device=dev)
        for idx in self.levels:
            par = self.parents[idx]
            keep = self.rigid[idx]
            moved = out[:, par] - P[:, par]
            new = P[:, idx] + moved                                    # non-rigid: follow the parent
            if keep.any():
                r = idx[keep]
                d = P[:, r] - P[:, self.parents[r]]
                n = torch.linalg.vector_norm(d, dim=-1, keepdim=True).clamp_min(1e-8)
                new[:, keep] = out[:, self.parents[r]] + d / n * L[:, r, None]
            out[:, idx] = new
        raw = torch.cat([to_features(out), raw[:, 3 * J:]], dim=1)
        return raw * scale + shift if self.affine is not None else raw


class BoneLengthLoss:
    """A loss term that holds predicted links at the target's lengths (``training.bone_loss``).

    Per-feature normalisation divides every coordinate by its spread over the data, which
    grows along the chain away from the root: a hand's position spreads over tens of
    centimetres, a finger link is 2-3 cm long. The same normalised error is then many
    centimetres at the end of a chain, larger than short bones themselves, and nothing in the
    coordinate-wise MSE ties a joint to its parent. This term compares, per sample and frame,
    the length of every link ``j -> parents[j]`` in the de-normalised prediction with its
    length in the target (on rigid links that is the bone's rest length; a link whose length
    changes in the data is held to the target's, which is still the right value):

        mean over links, frames, samples of ((|p_j - p_parent| - |t_j - t_parent|) / s)^2

    where ``s`` is the mean spread (normaliser scale) of the position features, so the term is
    in the same normalised units as the MSE and its weight does not depend on the rig's units.

    A zoo entry turns it on with ``training: {bone_loss: w}`` or, the same weight written as a
    loss term, ``loss: {mse: 1.0, bone_length: w}`` (``motionzoo.models.losses``). Issue 19
    words the term as the mean *absolute* change of each rigid link's length against the
    seed's; this one is squared (a smooth gradient at zero, the MSE's scale) and compares with
    the target frame's lengths, which on rigid links are the training skeleton's rest lengths
    and on non-rigid links the right value where the seed's is not. The metric IJV_bones is
    the absolute error against the seed.

    Args:
        parents: (K,) parent of each joint of the position block, as indices into the block
            (-1 for a root); ``LocalRepresentation.kept_parents`` or the skeleton's parents.
        mean, scale: the normaliser's ``mean_`` and ``scale_`` over all features (raw =
            normalised * scale + mean), or None when the model sees raw values.

    Example:
        >>> import numpy as np, torch
        >>> loss = BoneLengthLoss(np.array([-1, 0]), None, None)
        >>> t = torch.tensor([[0, 0, 0, 0, 1, 0.0]])       # bone of length 1
        >>> p = torch.tensor([[0, 0, 0, 0, 3, 0.0]])       # predicted 3 long
        >>> round(float(loss(t, p)), 4)                      # (3 - 1)^2, one link
        4.0
    """

    def __init__(self, parents: Any, mean: Any = None, scale: Any = None) -> None:
        parents = np.asarray(parents, dtype=np.int64).reshape(-1)
        self.children = np.flatnonzero(parents >= 0)
        self.link_parents = parents[self.children]
        if self.children.size == 0:
            raise ValueError("BoneLengthLoss: the skeleton has no links (every joint is a root)")
        n = 3 * parents.size
        self.n_position_features = n
        if (mean is None) != (scale is None):
            raise ValueError("BoneLengthLoss: give both the normaliser's mean and scale, or neither")
        if mean is not None:
            mean = np.asarray(mean, dtype=np.float64).reshape(-1)
            scale = np.asarray(scale, dtype=np.float64).reshape(-1)
            if mean.size < n or scale.size < n:
                raise ValueError(f"BoneLengthLoss: {parents.size} joints need {n} position features; "
                                 f"the normaliser has {mean.size}")
            mean, scale = mean[:n], scale[:n]
            self.unit = float(scale.mean())
        else:
            self.unit = 1.0
        self.mean, self.scale = mean, scale

    def lengths(self, y: torch.Tensor) -> torch.Tensor:
        """(..., D) normalised frames -> (..., links) link lengths in raw units."""
        x = y[..., :self.n_position_features].float()
        if self.mean is not None:
            x = (x * torch.as_tensor(self.scale, dtype=x.dtype, device=x.device)
                 + torch.as_tensor(self.mean, dtype=x.dtype, device=x.device))
        P = x.reshape(x.shape[:-1] + (-1, 3))
        d = P[..., self.children, :] - P[..., self.link_parents, :]
        return torch.sqrt((d * d).sum(-1) + 1e-12)

    def __call__(self, y_true: torch.Tensor, y_pred: torch.Tensor) -> torch.Tensor:
        err = (self.lengths(y_pred) - self.lengths(y_true).detach()) / self.unit
        return (err * err).mean()

    @classmethod
    def for_conventions(cls, conventions: Any) -> "BoneLengthLoss":
        """The term for a model's :class:`~motionzoo.conventions.Conventions` (its
        representation's position block and its normaliser).

        Raises:
            ValueError: the conventions have no skeleton (no parents to take links from).
        """
        if conventions is None or conventions.skeleton is None:
            raise ValueError("loss.bone_length / training.bone_loss needs the model's conventions "
                             "(skeleton and normaliser); fit the model on a MotionSequence "
                             "(model.fit(train)) or build it with motionzoo.build(name, dataset=train)")
        rep = conventions.representation
        parents = rep.kept_parents if rep is not None else np.asarray(conventions.skeleton.parents)
        norm = conventions.normalizer
        if norm is None:
            return cls(parents)
        return cls(parents, norm.mean_, norm.scale_)
