"""MotionSequence: sliding windows of joint positions as a ``keras.utils.PyDataset``."""
from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import keras
import numpy as np

from motionzoo.data.labels import TakeLabels, resolve_labels
from motionzoo.data.normalization import Normalizer
from motionzoo.data.representation import (
    LocalRepresentation,
    check_representation,
    mirror_global,
    rotate_global,
)
from motionzoo.data.root import check_root_mode, horizontal_mask, subtract_origin_inplace, up_axis_index
from motionzoo.data.sources import MotionStore, load_source
from motionzoo.data.windows import gather, gather_frames, window_index
from motionzoo.layout import to_joints

TARGETS = ("next", "sequence")
AUGMENTATIONS = ("mirror", "rotate", "transition")
#: ``augment=["transition"]``: the share of windows spliced into another, and the blend's frames
TRANSITION_SHARE, TRANSITION_FRAMES = 0.5, 10
_FIT_CHUNK_FRAMES = 1 << 16
_FIT_CHUNK_WINDOWS = 64


def _check_cm_per_unit(value: Any) -> float | None:
    """None (unknown scale) or a positive finite float; anything else is a ValueError."""
    if value is None:
        return None
    try:
        scale = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"cm_per_unit must be a positive number or None, found {value!r}") from None
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"cm_per_unit must be a positive number or None, found {value!r}")
    return scale


class MotionSequence(keras.utils.PyDataset):
    """Windows of consecutive frames from BVH files (or position arrays) with next-frame targets.

    Each sample is ``window`` consecutive frames of one file as a (window, 3J)
    float32 array, joint-major xyz (x_hips, y_hips, z_hips, x_spine, ...).
    Windows start every ``step`` frames; a window is used only when the frame
    after it exists in the same file, and that frame is its target. ``len(ds)``
    is the number of batches and ``ds[i]`` returns ``(X, y)`` with X
    (batch, window, 3J) and y (batch, 3J), or (batch, window, 3J) (X shifted by
    one frame) with ``targets="sequence"``. The last batch may be smaller.

    Windows are ``(file, start)`` pairs into each file's float32 positions;
    nothing is copied until a batch is assembled. Normalisation and root
    handling are applied per batch.

    Args:
        source: a BVH path, a directory (searched recursively for ``*.bvh``), a
            list of paths, or a list of position arrays (F, J, 3) / (F, 3J).
        window: frames per sample (paper: 200).
        step: frames between window starts (paper: 100).
        batch_size: samples per batch (paper: 32).
        shuffle: shuffle the windows, again at every epoch end, from ``seed``.
            With ``shuffle=False`` windows come in source order, then by start.
        seed: seed of the shuffling (None: not reproducible).
        targets: ``"next"`` (the frame after the window) or ``"sequence"``.
        normalize: standardise X and y with a :class:`Normalizer` fitted on these
            windows (the frames the model sees as input, after root handling).
        normalizer: a Normalizer to use instead (fitted on training data; fitted
            here if it is not fitted yet). ``split`` passes the training one on.
        root: ``"global"`` (positions as recorded; the paper and the zoo's paper
            entries) or ``"window"`` (relative to the root's ground projection
            at each window's first frame; see :mod:`motionzoo.data.root`).
        up_axis: the data's vertical axis (``root="window"``, ``"local"`` features, rotation and
            mirroring use it; the model's conventions record it): ``"auto"`` (the default) detects
            it from the skeleton (:func:`motionzoo.bvh.axes.common_up_axis`: the axis most files
            stand along; files standing along another are turned to it, with a warning; ``"y"``
            without a skeleton), or ``"y"``, ``"z"``, ``"x"`` to say it.
        joints: None, ``"shared"`` (joints all files share by name; warns with the joints it
            drops per file, in the first file's order) or a list of names (in that order
            where every parent comes before its children in it, e.g. a model's
            ``conventions.skeleton.names``; else in the first file's order).
        joint_map: rename each file's joints first, onto one set of names: ``"auto"``, a
            built-in family (``"cmu"``, ``"mixamo"``, ``"bandai_namco"``, ``"lafan1"``), a
            YAML file or a dict of ``old name: new name`` (see :mod:`motionzoo.data.joint_map`).
        min_shared: ``joints="shared"`` refuses to keep fewer than this fraction of the
            largest skeleton's joints (default 0.5; 0 turns the check off).
        skeleton: the skeleton of array sources (gives ``joint_names`` and ``parents``).
        fps: the dataset's frame rate: BVH files at other rates are resampled to it (default:
            the first file's rate); for array sources, their rate (default 120).
        representation: ``"global"`` (joint positions as recorded: the paper's), ``"local"``
            (facing-normalised positions plus root velocity, turning and height, Holden et
            al. 2016) or ``"root_velocity"`` (acLSTM's: pelvis-relative positions in world
            axes plus the pelvis's ground velocity); see :mod:`motionzoo.data.representation`.
            Windows, targets and the normaliser are in this representation; :meth:`seeds`
            always returns global positions, and generation converts back.
        augment: training-time augmentation, off by default: a list of ``"mirror"``
            (left/right, joint pairs matched by name; half the windows of a batch) and
            ``"rotate"`` (a random rotation about the up axis; a no-op for ``"local"``, which
            is facing-normalised) and ``"transition"`` (for a conditioned model's label inputs:
            half the windows of a batch go over into another window of the batch at a random
            frame in their middle half, blended over ``TRANSITION_FRAMES`` frames, with the
            labels switching there, so the model learns to change motion when its labels
            change: MultiAct-style transitions; batches then carry labels per frame,
            ``(B, T, F)``). Drawn per batch from ``seed``.
        cache_dir: position cache directory (default ``$MOTIONZOO_CACHE_DIR`` or
            ``~/.cache/motionzoo``; False disables the cache).
        cm_per_unit: centimetres per position unit, for metrics in cm (None, the default:
            unknown, so metrics stay in the data's own units and tables say "units").
        verbose: progress while reading, Keras' meaning: 0 silent, 1 a bar (a line when stdout
            is not a terminal), 2 one line; ``"auto"`` (default) 1 for long reads.
        shard: ``(index, count)`` for data-parallel training: this process's part of every
            batch (see :meth:`sharded`); ``batch_size`` stays the global batch. Default: whole
            batches.
        read_workers: processes that parse BVH files missing from the position cache
            (default 1; see :func:`motionzoo.data.sources.load_source`'s ``workers``). Not
            ``workers``, which is PyDataset's batch-loading option.
        labels: label fields per take (see :mod:`motionzoo.data.labels`): a
            :class:`~motionzoo.data.labels.TakeLabels`, a preset's name (``"bandai"``), the path
            of a CSV/JSON table, or a configuration mapping. Unfitted labels are fitted here on
            every file the dataset reads (a pattern: their labels; a table: all its rows), so
            the parts of :func:`split` share one vocabulary; give another dataset
            ``labels=ds.labels`` to read it with the same ids. Batches stay ``(X, y)``:
            :attr:`window_labels` and :meth:`batch_labels` give the label ids.
        **kwargs: ``workers``, ``use_multiprocessing``, ``max_queue_size`` for
            ``keras.utils.PyDataset``.

    Example:
        >>> ds = MotionSequence("data/bvh", window=200, step=100, seed=0)   # doctest: +SKIP
        >>> X, y = ds[0]                                                    # doctest: +SKIP
        >>> X.shape, y.shape                                                # doctest: +SKIP
        ((32, 200, 93), (32, 93))
        >>> model.fit(ds, epochs=10)                                        # doctest: +SKIP
    """

    def __init__(self, source: Any, *, window: int = 200, step: int = 100, batch_size: int = 32,
                 shuffle: bool = True, seed: int | None = None, targets: str = "next",
                 normalize: bool = True, normalizer: Normalizer | None = None, root: str = "global",
                 up_axis: str | int = "auto", joints: Any = None, skeleton: Any = None,
                 fps: float | None = None, cache_dir: Any = None, cm_per_unit: float | None = None,
                 representation: str = "global", augment: Any = None,
                 verbose: Any = "auto", read_workers: int = 1,
                 shard: tuple[int, int] | None = None, joint_map: Any = None,
                 min_shared: float = 0.5, labels: Any = None, label_inputs: bool = False,
                 _windows: tuple[np.ndarray, np.ndarray] | None = None,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        if targets not in TARGETS:
            raise ValueError(f"targets must be one of {TARGETS}; got {targets!r}")
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1; got {batch_size}")
        self.window, self.step, self.batch_size = int(window), int(step), int(batch_size)
        self.shard_index, self.shard_count = _check_shard(shard, self.batch_size)
        self.targets = targets
        self.root = check_root_mode(root)
        auto_up = isinstance(up_axis, str) and up_axis.lower() == "auto"
        self.up_axis = "y" if auto_up else "xyz"[up_axis_index(up_axis)]
        self.cm_per_unit = _check_cm_per_unit(cm_per_unit)
        self.shuffle, self.seed = bool(shuffle), seed
        self.representation = check_representation(representation)
        self.augment = _check_augment(augment)
        if self.representation != "global" and self.root != "global":
            raise ValueError(f"representation={self.representation!r} is already root-relative; "
                             "use root='global' with it")
        if isinstance(source, MotionStore):
            self._store = source
        else:
            self._store = load_source(source, window=self.window, skeleton=skeleton, fps=fps,
                                      joints=joints, cache_dir=cache_dir, verbose=verbose,
                                      workers=read_workers, joint_map=joint_map,
                                      min_shared=min_shared)
        st = self._store
        if auto_up:
            self.up_axis = _store_up_axis(st)
        self._rep = None
        self._arrays = st.arrays
        if self.representation != "global":
            self._rep, self._arrays = _local_features(st, self.up_axis, self.representation == "local")
        if _windows is None:
            _windows = window_index(st.lengths, self.window, self.step)
        self._file_idx = np.asarray(_windows[0], dtype=np.int64)
        self._start = np.asarray(_windows[1], dtype=np.int64)
        if np.any(self._start + self.window >= st.lengths[self._file_idx]):
            raise ValueError("a window's target frame lies outside its file")  # internal misuse
        self._hmask = horizontal_mask(self.up_axis).astype(np.float32)
        self.labels: TakeLabels | None = resolve_labels(labels)
        self._file_labels: dict[str, np.ndarray] = {}
        if self.labels is not None:
            if not self.labels.fitted:
                self.labels.fit(None if self.labels.kind == "table" else st.names)
            self._file_labels = self.labels.file_ids(st.names)   # per take; windows index into it
        self.label_inputs = bool(label_inputs)
        if self.label_inputs and self.labels is None:
            raise ValueError("MotionSequence: label_inputs=True feeds each window's label ids to a "
                             "conditioned model and needs labels= (a preset such as 'bandai', a "
                             "CSV/JSON table or a labels config)")

        if normalizer is not None:
            if not isinstance(normalizer, Normalizer):
                raise TypeError(f"normalizer must be a motionzoo Normalizer; got {type(normalizer).__name__}")
            self.normalizer: Normalizer | None = normalizer
            if not normalizer.fitted:
                self._fit(normalizer)
            elif normalizer.n_features_in_ != self.n_features:
                raise ValueError(f"normalizer was fitted on {normalizer.n_features_in_} features; "
                                 f"this dataset has {self.n_features}")
        elif normalize:
            self.normalizer = self._fit(Normalizer()) if self.n_windows else None
        else:
            self.normalizer = None
        self._set_norm_arrays()
        self._rng = np.random.default_rng(seed)
        # each shard augments its own windows: its own stream (one process: as before)
        aug_seed = None if seed is None else \
            [int(seed), 1] + ([self.shard_index] if self.shard_count > 1 else [])
        self._aug_rng = np.random.default_rng(aug_seed)
        u = "xyz".index(self.up_axis)
        self._ground = ((u - 1) % 3, (u + 1) % 3)
        self._root_joint = _moving_root(self._store)
        self._order = self._rng.permutation(self.n_windows) if self.shuffle else np.arange(self.n_windows)

    # ------------------------------------------------------------ properties
    @property
    def skeleton(self) -> Any:
        """The dataset's :class:`motionzoo.bvh.Skeleton` (None for arrays given without one)."""
        return self._store.skeleton

    @property
    def parents(self) -> np.ndarray | None:
        """(J,) parent index per joint, -1 for the root."""
        return self._store.parents

    @property
    def joint_names(self) -> list[str]:
        return list(self._store.joint_names)

    @property
    def n_features(self) -> int:
        """Values per frame the model sees: 3J for ``"global"``, ``representation_.n_features``
        for ``"local"``."""
        return int(self._arrays[0].shape[1])

    @property
    def n_joints(self) -> int:
        return self._store.n_features // 3

    @property
    def representation_(self) -> LocalRepresentation | None:
        """The :class:`LocalRepresentation` for ``representation="local"``, else None."""
        return self._rep

    @property
    def fps(self) -> float:
        return self._store.fps

    @property
    def files(self) -> list[str]:
        """The label (path) of each file that contributes windows to the store."""
        return list(self._store.names)

    @property
    def skipped(self) -> list[str]:
        """The files left out for being shorter than ``window + 1`` frames, as
        ``"path (N frames)"`` (the warning shows the first few)."""
        return list(self._store.skipped)

    @property
    def n_windows(self) -> int:
        return int(self._file_idx.shape[0])

    @property
    def index(self) -> tuple[np.ndarray, np.ndarray]:
        """``(file_idx, start)`` of every window, in source order (copies)."""
        return self._file_idx.copy(), self._start.copy()

    @property
    def label_vocabularies(self) -> dict[str, list[str]]:
        """``{field: labels}`` of :attr:`labels` (a label's id is its index); empty without labels."""
        return {} if self.labels is None else self.labels.vocabularies

    @property
    def window_labels(self) -> dict[str, np.ndarray]:
        """``{field: (n_windows,) int64 label ids}``, the label of each window's take, in source
        order like :attr:`index`; empty without labels.

        Example:
            >>> import numpy as np
            >>> from motionzoo.data.labels import TakeLabels
            >>> labels = TakeLabels(table={"array[0]": {"gait": "walk"}, "array[1]": {"gait": "run"}})
            >>> ds = MotionSequence([np.zeros((30, 6), "float32")] * 2, window=10, step=10,
            ...                     normalize=False, labels=labels)
            >>> ds.label_vocabularies, ds.window_labels["gait"].tolist()
            ({'gait': ['run', 'walk']}, [1, 1, 0, 0])
        """
        return {f: ids[self._file_idx] for f, ids in self._file_labels.items()}

    def batch_labels(self, i: int) -> dict[str, np.ndarray]:
        """``{field: (B,) int64 label ids}`` of the windows of batch ``i``, row for row as
        ``self[i]`` returns them (this epoch's shuffle; a shard's part and padding rows too);
        empty without labels."""
        if not self._file_labels:
            return {}
        sel, _ = self._selection(i)
        fi = self._file_idx[sel]
        return {f: ids[fi] for f, ids in self._file_labels.items()}

    @property
    def nbytes(self) -> int:
        """Bytes this dataset holds: positions (shared with its split siblings) + the index."""
        return self._store.nbytes + self._file_idx.nbytes + self._start.nbytes + self._order.nbytes

    # ---------------------------------------------------------- PyDataset API
    def __len__(self) -> int:
        return math.ceil(self.n_windows / self.batch_size)

    def __getitem__(self, i: int) -> tuple[Any, np.ndarray]:
        sel, weight = self._selection(i)
        X, y, flip = self._batch_flips(self._file_idx[sel], self._start[sel])
        if self.label_inputs:
            labels = self._label_rows(self._file_idx[sel], flip)
            if "transition" in self.augment:
                X, y, labels = self._transitions(X, y, labels)
            X = {"frames": X, "labels": labels}
        return (X, y) if weight is None else (X, y, weight)

    def _transitions(self, X: np.ndarray, y: np.ndarray, labels: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Splice about half the windows into another window of the batch (see ``augment``):
        frames, targets and (B, T, F) labels per frame."""
        B, W = X.shape[:2]
        per_frame = np.repeat(labels[:, None], W, axis=1)
        rows = np.flatnonzero(self._aug_rng.random(B) < TRANSITION_SHARE) if B > 1 else np.zeros(0, int)
        if not rows.size:
            return X, y, per_frame
        partner = (rows + self._aug_rng.integers(1, B, rows.size)) % B      # another window
        cut = self._aug_rng.integers(W // 4, max(3 * W // 4, W // 4 + 1), rows.size)
        # the whole sequence (frames and the target after the last): one splice serves both
        S = np.concatenate([X, y[:, -1:] if y.ndim == 3 else y[:, None]], axis=1)   # (B, W+1, D)
        t = np.arange(W + 1)
        w = np.clip((t[None] - cut[:, None] + 1) / TRANSITION_FRAMES, 0.0, 1.0)[..., None]
        S[rows] = (1 - w) * S[rows] + w * S[partner]        # right side: the unspliced batch
        per_frame[rows] = np.where((t[None, :W] >= cut[:, None])[..., None], labels[partner][:, None],
                                   per_frame[rows])
        X = np.ascontiguousarray(S[:, :W], dtype=X.dtype)
        y = np.ascontiguousarray(S[:, 1:] if y.ndim == 3 else S[:, W], dtype=y.dtype)
        return X, y, per_frame

    def _label_rows(self, fi: np.ndarray, flip: np.ndarray | None) -> np.ndarray:
        """(B, F) label ids of windows of files ``fi``, in field order; a mirrored window takes
        its label's mirror image where the labels define one (walk-left <-> walk-right)."""
        cols = []
        for field, ids in self._file_labels.items():
            col = ids[fi]
            mirror = getattr(self.labels, "mirror_ids", None)
            if flip is not None and flip.any() and mirror is not None:
                col = np.where(flip, mirror(field)[col], col)
            cols.append(col)
        return np.stack(cols, axis=1).astype(np.int64)

    def _selection(self, i: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The window indices of batch ``i`` and, for a shard, their sample weights (None
        otherwise): what :meth:`__getitem__` and :meth:`batch_labels` read."""
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"batch index {i} out of range for {n} batches")
        sel = self._order[i * self.batch_size:(i + 1) * self.batch_size]
        if self.shard_count == 1:
            return sel, None
        return _shard_of(sel, self.shard_index, self.shard_count)

    @property
    def local_batch_size(self) -> int:
        """Windows of a full batch this shard reads: ``batch_size // shard_count``."""
        return self.batch_size // self.shard_count

    def sharded(self, index: int, count: int) -> "MotionSequence":
        """This dataset as process ``index`` of ``count`` reads it in data-parallel training.

        Every process shuffles all the windows alike (from ``seed``) and cuts the same global
        batches of ``batch_size``; process ``index`` reads the ``index``-th of ``count`` equal
        parts of each (``batch_size / count`` windows), so over an epoch the processes read
        every window exactly once and take the same steps, on the same windows, as one
        process with the whole batch. Batches come with sample weights: 1 for a full batch;
        in the last, partial batch of ``r`` windows each part has ``ceil(r / count)`` rows,
        real windows weighted ``count * rows / r`` and padding rows (a copy, weight 0) where
        a part runs short, so the averaged gradient is the mean over the ``r`` windows, as
        with one process.

        Args:
            index: this process's rank, ``0 <= index < count``.
            count: the number of processes; must divide ``batch_size``.

        Returns:
            A MotionSequence over the same windows (positions shared, no copy).

        Raises:
            ValueError: ``index`` is out of range or ``count`` does not divide ``batch_size``.

        Example:
            >>> import numpy as np
            >>> ds = MotionSequence([np.zeros((400, 6), "float32")], window=10, step=10,
            ...                     batch_size=8, normalize=False, seed=0)
            >>> X, y, w = ds.sharded(1, 2)[0]              # process 1 of 2: half of each batch
            >>> X.shape, w.tolist()
            ((4, 10, 6), [1.0, 1.0, 1.0, 1.0])
        """
        return self.subset(self._file_idx, self._start, shard=(index, count))

    def on_epoch_end(self) -> None:
        """Reshuffle the windows (deterministically from ``seed``) when ``shuffle``."""
        if self.shuffle:
            self._order = self._rng.permutation(self.n_windows)

    # -------------------------------------------------------------- assembly
    def _raw(self, fi: np.ndarray, st: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Windows and targets after root handling, before normalisation."""
        arrays = self._arrays
        X = gather(arrays, fi, st, self.window)
        if self.targets == "next":
            y = gather_frames(arrays, fi, st + self.window)
        else:
            y = gather(arrays, fi, st, self.window, offset=1)
        if self.root == "window":
            origin = X[:, 0, :3] * self._hmask  # root joint is joint 0 in every BVH file
            subtract_origin_inplace(X, origin)
            subtract_origin_inplace(y, origin)
        return X, y

    def _augment(self, X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Mirror half the windows and/or rotate each about the up axis (training only); also
        which windows were mirrored (None without mirroring)."""
        B = X.shape[0]
        flip = None
        next_only = y.ndim == 2
        Y = y[:, None] if next_only else y
        if "mirror" in self.augment:
            flip = self._aug_rng.random(B) < 0.5
            if flip.any():
                if self._rep is not None:
                    X[flip] = self._rep.mirror_features(X[flip])
                    Y[flip] = self._rep.mirror_features(Y[flip])
                else:
                    c = X[flip, 0, 3 * self._root_joint + self._ground[0]]   # mirror about the root
                    X[flip] = mirror_global(X[flip], self.joint_names, self.up_axis, c[:, None])
                    Y[flip] = mirror_global(Y[flip], self.joint_names, self.up_axis, c[:, None])
        if "rotate" in self.augment and self._rep is None:
            angle = self._aug_rng.uniform(-np.pi, np.pi, B)
            g = [3 * self._root_joint + a for a in self._ground]
            center = X[:, 0, g]
            X[...] = rotate_global(X, angle, self.up_axis, center)
            Y[...] = rotate_global(Y, angle, self.up_axis, center)
        return X, (Y[:, 0] if next_only else Y), flip

    def _batch_flips(self, fi: np.ndarray, st: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        X, y = self._raw(fi, st)
        flip = None
        if self.augment:
            X, y, flip = self._augment(X, y)
        if self._mean is not None:
            X -= self._mean
            X *= self._inv
            y -= self._mean
            y *= self._inv
        return X, y, flip

    def _set_norm_arrays(self) -> None:
        if self.normalizer is None:
            self._mean = self._inv = None
        else:
            self._mean = self.normalizer.mean_.astype(np.float32)
            self._inv = (1.0 / self.normalizer.scale_).astype(np.float32)

    def _fit(self, normalizer: Normalizer) -> Normalizer:
        """Fit on the input frames of this dataset's windows (each frame weighted by how
        many windows contain it), after root handling: exactly what the model sees."""
        if self.n_windows == 0:
            raise ValueError("cannot fit a Normalizer on a dataset with no windows")
        normalizer._reset()
        if self.root == "global":
            for f in np.unique(self._file_idx):
                a = self._arrays[f]
                st = self._start[self._file_idx == f]
                cov = np.zeros(a.shape[0] + 1, dtype=np.int64)
                np.add.at(cov, st, 1)
                np.add.at(cov, st + self.window, -1)
                w = np.cumsum(cov[:-1])
                for c in range(0, a.shape[0], _FIT_CHUNK_FRAMES):
                    wc = w[c:c + _FIT_CHUNK_FRAMES]
                    keep = wc > 0
                    if keep.all():
                        normalizer.partial_fit(a[c:c + _FIT_CHUNK_FRAMES], sample_weight=wc)
                    elif keep.any():
                        normalizer.partial_fit(a[c:c + _FIT_CHUNK_FRAMES][keep], sample_weight=wc[keep])
        else:
            for c in range(0, self.n_windows, _FIT_CHUNK_WINDOWS):
                chunk = slice(c, c + _FIT_CHUNK_WINDOWS)
                X, _ = self._raw(self._file_idx[chunk], self._start[chunk])
                normalizer.partial_fit(X)
        return normalizer

    # -------------------------------------------------------------- helpers
    def seeds(self, n_seeds: int, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
        """Seed windows and the true frames that follow them, in raw (un-normalised) units.

        Only windows whose next ``n_frames`` frames exist in the same file qualify;
        ``n_seeds`` of them are picked evenly spread over the qualifying windows in
        source order (deterministic). With ``root="window"`` both arrays are
        relative to the seed's first-frame root projection, as the model saw them.

        Args:
            n_seeds: how many samples (fewer are returned, with a warning, if fewer qualify).
            n_frames: frames of ground truth after each seed.

        Returns:
            ``(seed (N, window, 3J), truth (N, n_frames, 3J))`` float32.
        """
        pick = self._seed_pick(n_seeds, n_frames, warn=True)
        fi, st = self._file_idx[pick], self._start[pick]
        seed = gather(self._store.arrays, fi, st, self.window)
        truth = gather(self._store.arrays, fi, st, n_frames, offset=self.window)
        if self.root == "window":
            origin = seed[:, 0, :3] * self._hmask
            subtract_origin_inplace(seed, origin)
            subtract_origin_inplace(truth, origin)
        return seed, truth

    def seed_count(self, n_frames: int) -> int:
        """How many windows are followed by ``n_frames`` frames of their file: the most seeds
        :meth:`seeds` can return for that continuation.

        Example:
            >>> ds.seed_count(400)                                                  # doctest: +SKIP
            5
        """
        if int(n_frames) < 1:
            raise ValueError(f"n_frames must be >= 1; got {n_frames}")
        lengths = self._store.lengths
        return int(np.count_nonzero(self._start + self.window + int(n_frames) <= lengths[self._file_idx]))

    def _seed_pick(self, n_seeds: int, n_frames: int, warn: bool = False) -> np.ndarray:
        """Indices of the windows :meth:`seeds` returns, in its order."""
        n_seeds, n_frames = int(n_seeds), int(n_frames)
        if n_seeds < 1 or n_frames < 1:
            raise ValueError(f"n_seeds and n_frames must be >= 1; got {n_seeds}, {n_frames}")
        lengths = self._store.lengths
        ok = np.flatnonzero(self._start + self.window + n_frames <= lengths[self._file_idx])
        if ok.size == 0:
            longest = int(lengths[np.unique(self._file_idx)].max()) if self.n_windows else 0
            raise ValueError(f"no window of this dataset is followed by {n_frames} frames in its file "
                             f"(window={self.window}, longest file {longest} frames, "
                             f"{self.n_windows} windows); ask for fewer frames")
        if ok.size < n_seeds:
            if warn:
                warnings.warn(f"only {ok.size} windows are followed by {n_frames} frames; "
                              f"returning {ok.size} seeds instead of {n_seeds}", stacklevel=3)
            return ok
        return ok[np.round(np.linspace(0, ok.size - 1, n_seeds)).astype(np.int64)]

    def seed_labels(self, n_seeds: int, n_frames: int) -> dict[str, np.ndarray]:
        """``{field: (N,) label ids}`` of the takes the windows of :meth:`seeds` come from, row
        for row (same arguments); empty without labels.

        Example:
            >>> ds.seed_labels(8, 60)["content"][:3]                              # doctest: +SKIP
            array([12, 12, 0])
        """
        pick = self._seed_pick(n_seeds, n_frames)
        return {f: ids[pick] for f, ids in self.window_labels.items()}

    def take_positions(self) -> list[np.ndarray]:
        """The whole takes (files) this dataset has windows of, in raw units: one (F_i, 3J)
        array each, in file order (views of the shared arrays: do not write into them)."""
        return [self._store.arrays[int(i)] for i in np.unique(self._file_idx)]

    def take_features(self) -> list[np.ndarray]:
        """The whole takes this dataset has windows of, in its representation and raw units
        (not normalised): one (F_i, n_features) array each, in the order of
        :meth:`take_positions` (views: do not write into them)."""
        return [self._arrays[int(i)] for i in np.unique(self._file_idx)]

    def take_label_ids(self) -> dict[str, np.ndarray]:
        """``{field: (takes,) ids}`` of the takes of :meth:`take_features`; empty without labels."""
        takes = np.unique(self._file_idx)
        return {f: ids[takes] for f, ids in self._file_labels.items()}

    def fixed_joint_mean(self) -> np.ndarray | None:
        """The mean positions (3 values per joint) of the joints a local representation keeps
        fixed (above the pelvis), over this dataset's takes; None for the global
        representation."""
        if self._rep is None:
            return None
        fixed = list(self._rep.fixed)
        if not fixed:
            return np.zeros(0)
        J = self._store.arrays[0].shape[1] // 3
        parts = [to_joints(a, J)[:, fixed].reshape(len(a), -1) for a in self.take_positions()]
        return np.concatenate(parts).mean(axis=0)

    def with_label_inputs(self, labels: Any = None) -> "MotionSequence":
        """The same windows, as a conditioned generator is fed them: batches
        ``({"frames": X, "labels": (B, F) ids}, y)`` (with ``labels``: read with those labels'
        ids, e.g. a model's ``conditioning.labels``).

        Raises:
            ValueError: the dataset has no labels and none are given.
        """
        labels = self.labels if labels is None else labels
        return self.subset(self._file_idx, self._start, labels=labels, label_inputs=True)

    def with_labels(self, labels: Any) -> "MotionSequence":
        """The same windows (and normaliser, shuffling, ...) with other labels per take, e.g. a
        classifier's (``ds.with_labels(classifier.labels)``: its vocabularies' ids).

        Raises:
            LabelError: a file the labels do not label (naming it and the pattern or table).
        """
        return self.subset(self._file_idx, self._start, labels=labels)

    def subset(self, file_idx: np.ndarray, start: np.ndarray, **overrides: Any) -> "MotionSequence":
        """A MotionSequence over some of this one's windows, sharing its positions (no copy)."""
        kw = dict(window=self.window, step=self.step, batch_size=self.batch_size, shuffle=self.shuffle,
                  seed=self.seed, targets=self.targets, root=self.root, up_axis=self.up_axis,
                  cm_per_unit=self.cm_per_unit, normalize=self.normalizer is not None,
                  representation=self.representation, augment=self.augment,
                  normalizer=self.normalizer, workers=self.workers,
                  use_multiprocessing=self.use_multiprocessing, max_queue_size=self.max_queue_size,
                  shard=(self.shard_index, self.shard_count) if self.shard_count > 1 else None,
                  labels=self.labels, label_inputs=self.label_inputs)
        kw.update(overrides)
        return MotionSequence(self._store, _windows=(file_idx, start), **kw)

    def __repr__(self) -> str:
        return (f"MotionSequence({self.n_windows} windows of {self.window} frames x {self.n_features} "
                f"from {len(np.unique(self._file_idx))} files, {len(self)} batches of "
                f"{self.batch_size}, targets={self.targets!r}, root={self.root!r}, "
                f"representation={self.representation!r}, "
                f"normalized={self.normalizer is not None}"
                + (f", labels={'+'.join(self.labels.fields)}" if self.labels is not None else "")
                + (f", shard {self.shard_index} of {self.shard_count}" if self.shard_count > 1 else "")
                + ")")


def _check_shard(shard: Any, batch_size: int) -> tuple[int, int]:
    if shard is None:
        return 0, 1
    try:
        index, count = (int(v) for v in shard)
    except (TypeError, ValueError):
        raise ValueError(f"shard must be (index, count); got {shard!r}") from None
    if count < 1 or not 0 <= index < count:
        raise ValueError(f"shard: expected 0 <= index < count, found index {index}, count {count}")
    if batch_size % count:
        raise ValueError(f"batch_size {batch_size} is not divisible by {count} processes: the "
                         f"global batch is split equally, so pick a batch_size that is a "
                         f"multiple of {count} (e.g. {count * max(1, round(batch_size / count))})")
    return index, count


def _shard_of(sel: np.ndarray, index: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Part ``index`` of ``count`` of a global batch ``sel`` and its sample weights."""
    r = sel.shape[0]
    rows = -(-r // count)
    part = sel[index * rows:(index + 1) * rows]
    weight = np.full(rows, count * rows / r, dtype=np.float32)
    if part.shape[0] < rows:   # a short part of the last batch: pad with weight-0 copies
        weight[part.shape[0]:] = 0.0
        filler = part[:1] if part.shape[0] else sel[:1]
        part = np.concatenate([part, np.repeat(filler, rows - part.shape[0])])
    return part, weight


def _check_augment(augment: Any) -> tuple[str, ...]:
    if augment in (None, False, (), []):
        return ()
    items = (augment,) if isinstance(augment, str) else tuple(augment)
    bad = [a for a in items if a not in AUGMENTATIONS]
    if bad:
        raise ValueError(f"augment must be a list of {AUGMENTATIONS}; got {list(items)!r}")
    return tuple(dict.fromkeys(items))


def _moving_root(store: MotionStore) -> int:
    """The pelvis: the joint global augmentation rotates and mirrors about."""
    if store.parents is None:
        return 0
    return LocalRepresentation(store.joint_names, store.parents).pelvis


def _store_up_axis(store: MotionStore) -> str:
    """``up_axis="auto"``: the axis most files stand along (detected from the skeleton, see
    :func:`motionzoo.bvh.axes.common_up_axis`); files standing along another are turned into it,
    in place and once per store, with a warning naming them. Without a skeleton: ``"y"``."""
    if "up_axis" in store.derived:
        return store.derived["up_axis"]
    from motionzoo.bvh.axes import common_up_axis, rotate_positions, rotate_skeleton, up_rotation

    axis = "y"
    if store.parents is not None and store.arrays:
        axis, found = common_up_axis(store.arrays, store.parents, store.joint_names)
        axis = axis.lstrip("-")
        turned = [i for i, a in enumerate(found) if a is not None and a != axis]
        for i in turned:
            R = up_rotation(found[i], axis)
            store.arrays[i] = np.ascontiguousarray(rotate_positions(store.arrays[i], R), dtype=np.float32)
            if i == 0 and store.skeleton is not None:
                store.skeleton = rotate_skeleton(store.skeleton, R)
        if turned:
            store.derived.clear()
            warnings.warn(f"up_axis='auto': {len(turned)} file(s) stand along another axis than the "
                          f"{axis} most files stand along, and were turned to it: "
                          + ", ".join(f"{Path(store.names[i]).name} ({found[i]})" for i in turned[:10])
                          + (" ..." if len(turned) > 10 else ""), stacklevel=4)
    store.derived["up_axis"] = axis
    return axis


def turn_up_axis(sequence: "MotionSequence", axis: str) -> None:
    """Turn a global-position ``sequence`` (and its store) to stand along ``axis``, in place.

    For evaluation data that stands along another axis than the model's: the positions are
    rotated from ``sequence.up_axis`` to ``axis`` (quarter or half turns, exact).

    Args:
        sequence: a MotionSequence of global positions (``representation="global"``).
        axis: ``"x"``, ``"y"`` or ``"z"``.

    Example:
        >>> turn_up_axis(test, model.conventions.up_axis)      # doctest: +SKIP
    """
    from motionzoo.bvh.axes import rotate_positions, rotate_skeleton, up_rotation

    axis = "xyz"[up_axis_index(axis)]
    if axis == sequence.up_axis:
        return
    if sequence.representation != "global":
        raise ValueError(f"turn_up_axis: only global positions can be turned; this sequence holds "
                         f"{sequence.representation!r} features")
    R = up_rotation(sequence.up_axis, axis)
    store = sequence._store
    for i, arr in enumerate(store.arrays):
        store.arrays[i] = np.ascontiguousarray(rotate_positions(arr, R), dtype=np.float32)
    if store.skeleton is not None:
        store.skeleton = rotate_skeleton(store.skeleton, R)
    store.derived.clear()
    store.derived["up_axis"] = axis
    sequence._arrays = store.arrays
    sequence.up_axis = axis
    sequence._hmask = horizontal_mask(axis).astype(np.float32)


def _local_features(store: MotionStore, up_axis: str,
                    facing: bool) -> tuple[LocalRepresentation, list[np.ndarray]]:
    """Local features of every file of ``store``, computed once and shared by its splits."""
    if store.parents is None:
        raise ValueError("representations 'local' and 'root_velocity' need the skeleton (joint "
                         "names and parents) to find the pelvis; pass skeleton= for array sources")
    key = ("local", up_axis, facing)
    cached = store.derived.get(key)
    if cached is None:
        rep = LocalRepresentation(store.joint_names, store.parents, up_axis, facing=facing)
        feats = [np.ascontiguousarray(rep.encode(a)[0], dtype=np.float32) for a in store.arrays]
        cached = store.derived[key] = (rep, feats)
    return cached
