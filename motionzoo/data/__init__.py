"""Datasets of joint positions: windows, normalisation, root handling, splits, cache, synthetic data.

Public names: :class:`MotionSequence` (a ``keras.utils.PyDataset`` of sliding
windows with next-frame targets), :class:`Normalizer`, :func:`split`, and the
root helpers of :mod:`motionzoo.data.root`.

Example:
    >>> import motionzoo
    >>> paths = motionzoo.datasets.make_synthetic("synthetic", n_files=4)   # doctest: +SKIP
    >>> train, val, test = motionzoo.split(paths, val=0.1, test=0.1)      # doctest: +SKIP
"""
from motionzoo.data.normalization import Normalizer
from motionzoo.data.root import from_root_frame, to_root_frame, to_window_frame, window_origin
from motionzoo.data.sequence import MotionSequence
from motionzoo.data.splits import split

__all__ = ["MotionSequence", "Normalizer", "split", "window_origin", "to_window_frame",
           "to_root_frame", "from_root_frame"]
