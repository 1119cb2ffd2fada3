"""BVH reading and writing, the ``Skeleton``, forward kinematics and IK.

Example:
    >>> from motionzoo.bvh import read_bvh
    >>> motion = read_bvh("01_01.bvh")            # doctest: +SKIP
    >>> motion.positions().shape                  # doctest: +SKIP
    (2752, 31, 3)
"""
from __future__ import annotations

import importlib
from typing import Any

from motionzoo.bvh.errors import BVHError
from motionzoo.bvh.kinematics import euler_to_matrix, matrix_to_euler
from motionzoo.bvh.motion import Motion
from motionzoo.bvh.reader import read_bvh
from motionzoo.bvh.skeleton import Skeleton
from motionzoo.bvh.writer import write_bvh

__all__ = ["BVHError", "Motion", "Skeleton", "euler_to_matrix", "matrix_to_euler",
           "positions_to_bvh", "read_bvh", "write_bvh"]


def __getattr__(name: str) -> Any:
    # ik.py is optional at import time: a missing or broken IK module must not break reading.
    if name == "positions_to_bvh":
        value = importlib.import_module("motionzoo.bvh.ik").positions_to_bvh
        globals()[name] = value
        return value
    raise AttributeError(f"module 'motionzoo.bvh' has no attribute {name!r}")
