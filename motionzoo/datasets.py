"""Data sources users call by name.

Example:
    >>> from motionzoo.datasets import make_synthetic
    >>> paths = make_synthetic("synthetic", n_files=8, n_frames=1200)   # doctest: +SKIP
    >>> len(paths)                                                      # doctest: +SKIP
    8
"""
from motionzoo.data.synthetic import KINDS, make_synthetic, synthetic_skeleton

__all__ = ["make_synthetic", "synthetic_skeleton", "KINDS"]
