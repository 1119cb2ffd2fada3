"""What a trained model needs to generate on its own: its data conventions.

A model of the zoo is trained on frames in some units, normalised, in some representation, at
some frame rate, for one skeleton. :class:`Conventions` holds these facts; a
:class:`motionzoo.models.MotionModel` carries them as ``model.conventions`` and saves them, as
plain data, inside its ``.keras`` file (``get_config``), so ``keras.saving.load_model`` gives
back a model that :func:`motionzoo.generate` can use without a run directory::

    model = motionzoo.load("runs/long")            # or a .keras file, or a preset name
    motion = motionzoo.generate(model, "walk.bvh", 1000)
    motionzoo.write_bvh("walk_continued.bvh", motion)

A model built in Python gets them from its training data: ``motionzoo.build(name,
dataset=train)`` and ``model.fit(train)`` on a ``MotionSequence`` attach them, and every
``model.save`` / ``keras.callbacks.ModelCheckpoint`` file keeps them. A model without them
refuses a BVH / Motion seed with :class:`ConventionsError` (see :func:`missing_conventions`).

Example:
    >>> import numpy as np
    >>> from motionzoo.bvh import Skeleton
    >>> sk = Skeleton(["Hips", "LeftUpLeg", "RightUpLeg"], [-1, 0, 0],
    ...               [[0, 0, 0], [10, 0, 0], [-10, 0, 0]],
    ...               [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
    ...                 "Yrotation")] + [("Zrotation", "Xrotation", "Yrotation")] * 2)
    >>> conv = Conventions(skeleton=sk, fps=30, window=60, representation="local")
    >>> Conventions.from_config(conv.get_config()).representation.n_features
    12
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

__all__ = ["Conventions", "ConventionsError", "get_conventions", "missing_conventions"]

_FORMAT = "motionzoo.conventions/1"

#: How a model gets its conventions; every "does not carry its conventions" message ends so.
ATTACH_HINT = ("build it with motionzoo.build(name, dataset=train), fit it on a MotionSequence "
               "(model.fit(train)), set model.conventions = motionzoo.Conventions.from_dataset("
               "train), or load a run directory or preset with motionzoo.load(...)")


class ConventionsError(ValueError):
    """A model lacks the data conventions an operation needs (the message says how to attach them)."""


def missing_conventions(source: str, needs: str) -> ConventionsError:
    """The one error for a model that carries no conventions where ``needs`` them.

    Args:
        source: what the model is (``"generate: the model"``, a file name, ...).
        needs: what the conventions are needed for.

    Example:
        >>> str(missing_conventions("the model", "a BVH seed")).split(" (")[0]
        'the model does not carry its conventions'
    """
    return ConventionsError(f"{source} does not carry its conventions (normaliser, representation, "
                            f"skeleton, fps, window, cm per unit); {needs}. To attach them, "
                            f"{ATTACH_HINT}")


class Conventions:
    """A model's data conventions: normaliser, skeleton, frame rate, window, representation, units.

    Args:
        normalizer: the fitted :class:`motionzoo.data.Normalizer` the model's inputs and outputs
            are in (None: the model sees raw values).
        skeleton: the :class:`motionzoo.bvh.Skeleton` of the training data (joint names, parents,
            offsets, channels); generated positions are written back on it.
        fps: the frame rate the model was trained at (frames per second).
        window: frames per training window (the seed length ``generate`` takes from a Motion).
        representation: ``"global"``, ``"local"`` or ``"root_velocity"``
            (:mod:`motionzoo.data.representation`); rebuilt from the skeleton on demand.
        cm_per_unit: centimetres per position unit of the data (for IJV/MID in cm); None
            when the scale is unknown.
        up_axis: the data's up axis (``"y"`` for BVH).

    Example:
        >>> Conventions(fps=30, window=60).get_config()["fps"]
        30.0
    """

    def __init__(self, normalizer: Any = None, skeleton: Any = None, fps: float | None = None,
                 window: int | None = None, representation: str = "global",
                 cm_per_unit: float | None = None, up_axis: str = "y") -> None:
        from motionzoo.data.representation import check_representation

        self.normalizer = normalizer
        self.skeleton = skeleton
        self.fps = None if fps is None else float(fps)
        self.window = None if window is None else int(window)
        self.representation_name = check_representation(str(representation))
        self.cm_per_unit = None if cm_per_unit is None else float(cm_per_unit)
        self.up_axis = str(up_axis)
        if self.representation_name != "global" and skeleton is None:
            raise ValueError(f"Conventions: representation {self.representation_name!r} needs the "
                             f"skeleton (joint names and parents); found skeleton=None")
        self._rep: Any = None

    @property
    def representation(self) -> Any:
        """The representation object (a ``LocalRepresentation``), or None for global positions."""
        from motionzoo.data.representation import make_representation

        if self.representation_name == "global" or self.skeleton is None:
            return None
        if self._rep is None:
            self._rep = make_representation(self.representation_name, self.skeleton.names,
                                            self.skeleton.parents, self.up_axis)
        return self._rep

    @property
    def joint_names(self) -> list[str] | None:
        return None if self.skeleton is None else list(self.skeleton.names)

    @property
    def parents(self) -> np.ndarray | None:
        return None if self.skeleton is None else np.asarray(self.skeleton.parents)

    # ---------------------------------------------------------------- persistence
    def get_config(self) -> dict[str, Any]:
        """Plain, JSON-serialisable data (the normaliser's mean and scale as lists)."""
        return {"format": _FORMAT,
                "normalizer": None if self.normalizer is None else self.normalizer.to_dict(),
                "skeleton": None if self.skeleton is None else self.skeleton.get_config(),
                "fps": self.fps, "window": self.window,
                "representation": self.representation_name,
                "cm_per_unit": self.cm_per_unit, "up_axis": self.up_axis}

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> "Conventions":
        """Inverse of :meth:`get_config`.

        Raises:
            ValueError: not a conventions mapping (the message names what was found).
        """
        from motionzoo.bvh import Skeleton
        from motionzoo.data import Normalizer

        if not isinstance(config, Mapping) or config.get("format") != _FORMAT:
            found = config.get("format") if isinstance(config, Mapping) else type(config).__name__
            raise ValueError(f"not a motionzoo conventions mapping: expected format {_FORMAT!r}, "
                             f"found {found!r}")
        norm = config.get("normalizer")
        sk = config.get("skeleton")
        return cls(normalizer=None if norm is None else Normalizer.from_dict(norm),
                   skeleton=None if sk is None else Skeleton.from_config(sk),
                   fps=config.get("fps"), window=config.get("window"),
                   representation=config.get("representation", "global"),
                   cm_per_unit=config.get("cm_per_unit"), up_axis=config.get("up_axis", "y"))

    @classmethod
    def from_dataset(cls, dataset: Any, config: Mapping[str, Any] | None = None) -> "Conventions":
        """The conventions of a model trained on ``dataset`` (a ``MotionSequence``).

        The dataset's own values are what the model sees, so they win; the config fills in only
        what the dataset does not say (its ``data.window`` and ``data.representation``).

        Args:
            dataset: gives the normaliser, skeleton, fps, window, representation and cm_per_unit.
            config: the zoo config (its ``data`` section), for what the dataset lacks.

        Example:
            >>> model.conventions = Conventions.from_dataset(train)          # doctest: +SKIP
        """
        data = dict((config or {}).get("data") or {})
        window = getattr(dataset, "window", None)
        representation = getattr(dataset, "representation", None)
        return cls(normalizer=getattr(dataset, "normalizer", None),
                   skeleton=getattr(dataset, "skeleton", None),
                   fps=getattr(dataset, "fps", None),
                   window=data.get("window") if window is None else window,
                   representation=(data.get("representation", "global")
                                   if not isinstance(representation, str) else representation),
                   cm_per_unit=getattr(dataset, "cm_per_unit", None),
                   up_axis=getattr(dataset, "up_axis", "y"))

    def __repr__(self) -> str:
        joints = None if self.skeleton is None else self.skeleton.n_joints
        return (f"Conventions(representation={self.representation_name!r}, fps={self.fps}, "
                f"window={self.window}, joints={joints}, cm_per_unit={self.cm_per_unit}, "
                f"normalizer={'yes' if self.normalizer is not None else 'no'})")


def get_conventions(model: Any) -> Conventions | None:
    """``model.conventions`` when the model carries them, else None (any object)."""
    conv = getattr(model, "conventions", None)
    return conv if isinstance(conv, Conventions) else None
