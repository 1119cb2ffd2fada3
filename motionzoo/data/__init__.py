"""Datasets of joint positions: windows, normalisation, root handling, splits, cache, synthetic data.

Public names: :class:`MotionSequence` (a ``keras.utils.PyDataset`` of sliding
windows with next-frame targets), :class:`Normalizer`, :func:`split`, the
root helpers of :mod:`motionzoo.data.root`, and the labels per take of
:mod:`motionzoo.data.labels` (:class:`TakeLabels`, :func:`label_presets`,
:class:`LabelError`).

Example:
    >>> import motionzoo
    >>> paths = motionzoo.datasets.make_synthetic("synthetic", n_files=4)   # doctest: +SKIP
    >>> train, val, test = motionzoo.split(paths, val=0.1, test=0.1)      # doctest: +SKIP

Labels per take (content and style from Bandai-Namco's file names), and per window:

    >>> from motionzoo.data import TakeLabels
    >>> labels = TakeLabels.from_preset("bandai")
    >>> labels.labels_for("dataset-1_walk-left_proud_001.bvh")
    {'content': 'walk-left', 'style': 'proud'}
    >>> labels.encode("content", "walk-left"), labels.n_labels
    (14, {'content': 16, 'style': 15})
    >>> ds = MotionSequence("bandai_namco_dataset1", labels="bandai")        # doctest: +SKIP
    >>> ds.window_labels["style"][:3], ds.label_vocabularies["style"][:2]   # doctest: +SKIP
    (array([0, 0, 0]), ['active', 'angry'])
"""
from motionzoo.data.labels import LabelError, TakeLabels, label_presets, resolve_labels
from motionzoo.data.normalization import Normalizer
from motionzoo.data.root import from_root_frame, to_root_frame, to_window_frame, window_origin
from motionzoo.data.sequence import MotionSequence
from motionzoo.data.splits import split

__all__ = ["MotionSequence", "Normalizer", "split", "window_origin", "to_window_frame",
           "to_root_frame", "from_root_frame", "TakeLabels", "LabelError", "label_presets",
           "resolve_labels"]
