"""Motion generation: continue a seed window frame by frame, and save the result.

Two schemes produce the same first frame (``model.predict(seed)``):

- ``mode="window"`` is the paper's scheme (Khan et al. 2017, section 3): predict the
  next frame from the window, append it, drop the oldest frame and run the whole
  window again. Each new frame costs a full ``T``-step pass.
- ``mode="stateful"`` runs the seed through the model once (for a ``MotionModel``
  one full-sequence pass of its recurrent layers, otherwise one ``model.step`` per
  seed frame), then feeds each prediction back with one ``step``, carrying the
  recurrent state. Each new frame costs one step, about
  ``T`` times less (``benchmarks/generation.py`` prints the ratio).

The two are not the same function after the first frame: the window scheme
restarts the recurrent state from zero on a window that has lost its oldest
frame, while the stateful scheme keeps the whole history. For an LSTM whose
forget gates let the memory of the dropped frames fade within the window the
difference is at float32 rounding level (the tests: 1e-5 over 15 frames for a
60-frame window; ``benchmarks/generation.py`` prints it for paper-size LSTM3); a
trained model with long memory can drift apart (the tests build one that does). Use ``"window"``
to reproduce the paper's numbers and ``"stateful"`` for speed.

Example:
    >>> import numpy as np, motionzoo
    >>> model = motionzoo.build("lstm1", input_dim=6, units=8)
    >>> seed = np.zeros((4, 20, 6), "float32")
    >>> motionzoo.generate(model, seed, 10, mode="stateful").shape
    (4, 10, 6)
"""
from __future__ import annotations

import bisect
import contextlib
import os
import warnings
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import keras
import numpy as np
from keras import ops

from motionzoo._io import atomic_open
from motionzoo._progress import resolve_verbose, stdout_is_terminal
from motionzoo.layout import to_features, to_joints
from motionzoo.models.stepper import FrameStepper

__all__ = ["generate", "generate_chunks", "seed_window", "prepare_seed", "SeedWindow", "save_npz",
           "save_npz_chunks", "load_npz", "MODES", "GenerationDiverged", "STREAM_CHUNK",
           "check_output_size", "check_disk_space"]

MODES = ("auto", "window", "stateful")

#: Frames per part when a take is generated and written in parts (generate_chunks, and the CLI's
#: .bvh / .npz output): the memory bound applies to one part.
STREAM_CHUNK = 10_000

# verbose="auto" shows a progress bar when stdout is a terminal and the run
# costs at least this many recurrent time steps (window: frames x T per chunk).
_AUTO_PROGBAR_STEPS = 20_000


def _no_grad():
    """Inference context: no autograd graph (torch), nothing elsewhere."""
    if keras.backend.backend() == "torch":
        import torch

        return torch.no_grad()
    return contextlib.nullcontext()


def _supports_stateful(model: Any) -> bool:
    return callable(getattr(model, "step", None)) and callable(
        getattr(model, "get_initial_state", None))


def _last_frame(y):
    """(B, 3J) from a "last" model, the last time step from a "sequence" model."""
    return y[:, -1] if len(y.shape) == 3 else y


def _check_seed(seed: Any) -> tuple[np.ndarray, bool]:
    arr = np.asarray(seed)
    if arr.ndim not in (2, 3):
        raise ValueError(
            "generate: seed must be (N, T, 3J) or (T, 3J) frames; "
            f"found an array of shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"generate: seed must be numeric; found dtype {arr.dtype}")
    single = arr.ndim == 2
    if single:
        arr = arr[None]
    if arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ValueError(f"generate: seed needs at least one frame and one feature; "
                         f"found shape {np.asarray(seed).shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("generate: seed contains NaN or inf values")
    return arr, single


def _resolve_verbose(verbose: Any, work_steps: int) -> int:
    # "auto" keeps a log quiet: a bar on a terminal for long runs, nothing otherwise
    if verbose == "auto" and not stdout_is_terminal():
        return 0
    return resolve_verbose(verbose, long_job=work_steps >= _AUTO_PROGBAR_STEPS,
                           what="generate: verbose")


def _check_prediction(y, dim: int):
    if len(y.shape) != 2 or int(y.shape[-1]) != dim:
        raise ValueError(
            f"generate: the model predicts frames of shape {tuple(y.shape)} but the seed has "
            f"{dim} features per frame; generation feeds predictions back, so the model must "
            f"map (B, T, {dim}) to (B, {dim}) or (B, T, {dim})")
    return y


def _identity(y):
    return y


class _BatchLabels:
    """The label schedule of one batch of sequences: ids and embeddings per segment, and the
    segment of each generated frame (frame k is the k-th prediction, 0 after the seed)."""

    def __init__(self, model: Any, schedule: list, rows: slice) -> None:
        self.starts = [start for start, _ in schedule]
        self.ids = [ops.convert_to_tensor(ids[rows]) for _, ids in schedule]
        self.embeddings = [model.label_condition(ids) for ids in self.ids]

    def _segment(self, k: int) -> int:
        return bisect.bisect_right(self.starts, k) - 1

    def condition(self, k: int):
        return self.embeddings[self._segment(k)]

    def inputs(self, x, k: int):
        return {"frames": x, "labels": self.ids[self._segment(k)]}


def _window_frames(model, x, post=_identity, draw=None, labels=None):
    """Paper scheme: (B, T, D) tensor -> an endless iterator of (B, D) predicted frames (with
    ``draw``, a FrameSampler: frames drawn from the model's stochastic head; with ``labels``, a
    _BatchLabels: the labels of each frame)."""
    dim, first, k = int(x.shape[-1]), True, 0
    while True:
        inputs = x if labels is None else labels.inputs(x, k)
        k += 1
        if draw is None:
            y = _last_frame(model(inputs, training=False))
        else:
            y = draw(_last_frame(model.distribution(inputs, training=False)))
        if first:
            _check_prediction(y, dim)
            first = False
        y = post(y)
        yield y
        # drop the oldest frame, append the prediction
        x = ops.concatenate([x[:, 1:], ops.expand_dims(y, 1)], axis=1)


def _sequence_states(model, x, condition=None):
    """Recurrent states after the frames ``x`` (B, T, D) from one full-sequence pass, or None.

    A seed fed one ``step`` at a time costs T small matmuls per layer; the layers' own
    sequence kernels (``keras.layers.RNN.inner_loop``) do the same in one input matmul
    and are several times faster. This applies to models that, like
    ``motionzoo.models.MotionModel``, chain ``recurrent_layers`` (Keras RNN layers) and
    lay out their states layer by layer; anything else returns None and is seeded with
    ``step``.
    """
    layers = getattr(model, "recurrent_layers", None)
    if not layers or not all(
            isinstance(layer, keras.layers.RNN) and not layer.go_backwards and not layer.stateful
            and callable(getattr(layer, "get_initial_state", None)) for layer in layers):
        return None
    batch = int(x.shape[0])
    h, states = (x if condition is None else model._with_condition(x, condition)), []
    for layer in layers:
        init = list(layer.get_initial_state(batch))
        last, outputs, new = layer.inner_loop(sequences=h, initial_state=init, mask=None,
                                              training=False)
        new = list(new) if isinstance(new, (list, tuple)) else [new]
        if len(new) != len(init):
            return None
        states.extend(new)
        h = outputs if layer.return_sequences else ops.expand_dims(last, 1)
    if len(states) != len(model.get_initial_state(batch)):
        return None
    return states


def _stateful_frames(model, x, post=_identity, draw=None, labels=None):
    """Seed once through ``step``, then one ``step`` per new frame carrying the state: an endless
    iterator of (B, D) frames (the state lives in the iterator, so parts taken from it in turn
    continue one another exactly). With ``labels`` (a _BatchLabels) the seed is read with the
    first segment's labels and every frame with its own: the state carries through a switch."""
    batch, length = int(x.shape[0]), int(x.shape[1])
    seed_cond = {} if labels is None else {"condition": labels.condition(0)}
    states = _sequence_states(model, x[:, :-1], **seed_cond) if length > 1 else None
    sampled = {} if draw is None else {"sampler": draw}
    if states is not None:
        y, states = model.step(x[:, -1], states, **sampled, **seed_cond)
    else:
        states = model.get_initial_state(batch)
        y = None
        for t in range(length):   # only the last step's frame is kept: draw only there
            y, states = model.step(x[:, t], states, **(sampled if t == length - 1 else {}), **seed_cond)
    last = post(_check_prediction(_last_frame(y), int(x.shape[-1])))
    yield last
    # the frames after the first on raw weights (same numbers, ~2x faster) where the model allows
    stepper = FrameStepper.from_model(model, batch, sampler=draw)
    if stepper is not None:
        stepper.set_states(states)

        def step(frame, k):
            return stepper(frame, **({} if labels is None else {"condition": labels.condition(k)}))
    else:
        def step(frame, k):
            nonlocal states
            cond = {} if labels is None else {"condition": labels.condition(k)}
            y, states = model.step(frame, states, **sampled, **cond)
            return y
    k = 1
    while True:
        last = post(_last_frame(step(last, k)))
        k += 1
        yield last


def generate(
    model: Any,
    seed: Any,
    n_frames: int,
    *,
    mode: str = "auto",
    batch_size: int = 32,
    normalizer: Any = None,
    verbose: Any = "auto",
    representation: Any = None,
    parents: Any = None,
    constrain_bones: bool | None = None,
    start: int = 0,
    include_seed: bool = False,
    fix_feet: bool = False,
    up_axis: str = "auto",
    sample: bool = False,
    temperature: float | None = None,
    random_state: Any = None,
    labels: Any = None,
    path: Any = None,
) -> Any:
    """Continue a seed by ``n_frames`` predicted frames.

    A model that carries its conventions (``model.conventions``: every model ``motionzoo train``
    saves, ``motionzoo.load`` returns, or a preset) needs nothing else: its normaliser and
    representation are used, a Motion / BVH seed is resampled to its frame rate and its joints
    are taken by name, and the result is a ``Motion`` on its skeleton. Explicit arguments win.

    Args:
        model: a ``keras.Model`` mapping (B, T, D) to the next frame (B, D), or to
            (B, T, D) when its ``output_mode`` is ``"sequence"`` (then the last
            time step is the prediction). Zoo models (``motionzoo.models.MotionModel``)
            also offer ``get_initial_state(batch_size)`` and ``step(frame, states)``,
            which ``mode="stateful"`` needs, and carry their conventions.
        seed: a :class:`motionzoo.Motion` or the path of a BVH file (the seed window is
            ``window`` frames from frame ``start``, after resampling to the model's fps), or
            raw (un-normalised) global positions: (N, T, 3J) seed windows or one (T, 3J) window
            (joint positions (N, T, J, 3) or (T, J, 3) are taken too, and the result comes back
            in the same layout). A Motion / BVH seed needs a model that carries its conventions
            (``motionzoo.build(name, dataset=train)``, ``model.fit(train)`` on a
            ``MotionSequence``, ``motionzoo.load``); without them generate raises
            :class:`motionzoo.conventions.ConventionsError` saying how to attach them.
        n_frames: how many frames to generate per seed (>= 0); the whole take is held in memory
            (:func:`check_output_size` refuses one that cannot fit): for longer takes, generate
            them in parts with :func:`generate_chunks`.
        mode: ``"window"`` (the paper's scheme, re-runs the whole window per frame),
            ``"stateful"`` (one recurrent step per frame; about T times faster), or
            ``"auto"`` (the default): stateful when the model offers ``step`` and
            ``get_initial_state``, window otherwise. The two agree on the first
            frame and differ slightly afterwards (see the module docstring); use
            ``"window"`` to reproduce the paper.
        batch_size: seeds processed together; bounds memory.
        normalizer: a fitted ``motionzoo.data.Normalizer`` (anything with ``transform`` /
            ``inverse_transform`` on (..., D) arrays) the model was trained with. Default: the
            model's own (``model.conventions.normalizer``). Passing one to a model that carries
            one is deprecated (DeprecationWarning; the argument still wins for one release).
        verbose: ``"auto"`` shows a ``keras.utils.Progbar`` (counting generated
            frames) when stdout is a terminal and the run is long; 0 never; 1 a bar (one line
            when stdout is not a terminal); 2 one line when done.
        representation: the model's frame representation when it is not the global
            positions: a :class:`motionzoo.data.representation.LocalRepresentation` (e.g. a
            dataset's ``representation_``) or a name (``"local"``, ``"root_velocity"``,
            ``"global"``). The seed (global positions) is encoded, the predicted root motion
            integrated from the seed's last frame, and the result returned as global positions.
            Default: the model's own (``model.conventions.representation``), else global.
        parents: (J,) parent per joint, needed by ``constrain_bones`` for global positions;
            default the model's skeleton's.
        constrain_bones: project every generated frame onto the seed's bone lengths before
            feeding it back (see :mod:`motionzoo.bones`); links that change length in the seed
            are left as predicted. Default (None): the model's ``generation.constrain_bones``
            config, else False.
        start: with a Motion / BVH seed, the first frame of the seed window (at the model's fps).
        include_seed: with a Motion / BVH seed, the returned Motion starts with the seed window.
        up_axis: with a Motion / BVH seed, its up axis: ``"auto"`` (the default) detects it from
            the seed's skeleton (spine and legs over the window); ``"y"``, ``"z"`` or ``"x"`` say
            it. A seed standing along another axis than the model's (Blender exports Z-up) is
            turned into the model's frame, and the result written back in the seed's axes.
        fix_feet: lock planted feet in the generated frames (:func:`motionzoo.feet.fix_feet`):
            contacts and thresholds from the seed window, two-bone leg IK, bone lengths kept
            (IJV unchanged), only the legs' knees, ankles and toes move; a contact that began
            in the seed stays where the seed left it. Needs the skeleton's joint names and fps
            (a model with conventions, or a Motion / BVH seed), with foot joints among them.
        sample: for a model with a stochastic head (``architecture.output_head: gaussian`` or
            ``mdn``), draw every generated frame from the head's distribution and feed the draw
            back, so one seed gives many takes. False (the default): the mean (Gaussian) or the
            mean of the most likely component (MDN), as ``predict`` gives.
        temperature: with ``sample=True``, a finite number > 0 that scales the standard
            deviation; for an MDN the mixture weights are also sharpened to
            ``softmax(logits / temperature)`` (Graves 2013). Towards 0 a draw tends to the
            ``sample=False`` frame. Default (None): the model's ``generation.temperature``
            config (``lstm3_long_small_cond``: 0.5, where sampled test takes move like the data),
            else 1.0.
        random_state: with ``sample=True``, scikit-learn's convention: None (not reproducible),
            an int, a ``numpy.random.RandomState`` / ``Generator`` or a ``torch.Generator``; the
            same value gives the same takes.
        labels: for a model conditioned on labels (``model.conditioned``, e.g.
            ``lstm3_long_small_cond``): what to generate. ``{"content": "run", "style": "old"}``
            (every seed alike; every field the model knows), ``{field: [label per seed]}``, or a
            schedule ``[(0, {...}), (300, {...}), ...]`` whose frames (0 first, increasing) are
            generated frames at which the labels switch; the recurrent state carries through a
            switch, the transition is the model's. The seed window is read with the first labels.
            None for an unconditioned model.
        path: a commanded root path for a model in the ``local`` representation
            (:mod:`motionzoo.control`): a :class:`~motionzoo.control.RootPath`, waypoints (K, 2) in
            cm on the ground axes (x, z for Y up) relative to where the seed's last frame stands,
            or their text ``"0,0 300,0 300,300"``. Every generated frame's turning is steered
            towards the path (pure pursuit, at the model's own speed) before it is fed back, so
            the body follows; :func:`motionzoo.control.path_error` measures the distance.

    Returns:
        With a Motion / BVH seed: a :class:`motionzoo.Motion` on the model's skeleton (the
        seed's when the model carries none) at the model's fps, in the seed's axes, ready for
        :func:`motionzoo.write_bvh` (rotations solved from the positions by
        :func:`motionzoo.positions_to_bvh`; rotations the positions leave open, such as a static
        root's, are the seed's, and joints that carry their own translation get the seed's rest
        OFFSET). With an array seed: float32 (N, n_frames, 3J) in
        raw units, or (n_frames, 3J) for a single (T, 3J) window; the seed is not included.

    Raises:
        ValueError: bad seed shape / values, a seed lacking the model's joints or too short for
            its window, frames with another number of values than the model takes, unknown
            ``mode``, negative ``n_frames``, or ``mode="stateful"`` for a model without ``step``;
            ``sample=True`` for a model without a stochastic head, a ``temperature`` that is not
            > 0, or a ``random_state`` of another kind.
        motionzoo.conventions.ConventionsError: (a ValueError) a Motion / BVH seed for a model
            without conventions, or an array seed that does not fit such a model.

    Example:
        >>> model = motionzoo.load("lstm3_long_small")                      # doctest: +SKIP
        >>> motion = motionzoo.generate(model, "walk.bvh", 1000)            # doctest: +SKIP
        >>> motionzoo.write_bvh("walk_continued.bvh", motion)              # doctest: +SKIP
        >>> frames = motionzoo.generate(model, seeds, 400)   # arrays in, arrays out  # doctest: +SKIP
        >>> frames.shape                                                    # doctest: +SKIP
        (500, 400, 66)
    """
    from motionzoo.conventions import get_conventions

    conv = get_conventions(model)
    if normalizer is not None and conv is not None and conv.normalizer is not None:
        warnings.warn("generate: normalizer= is no longer needed, the model carries its own "
                      "normaliser (model.conventions.normalizer); the one passed is used for now, "
                      "and the argument goes away in the next release", DeprecationWarning,
                      stacklevel=2)
    if normalizer is None and conv is not None:
        normalizer = conv.normalizer
    if seed is None:   # a conditioned model starts from its labels' neutral pose
        seed = neutral_seed(model, labels)
        rep = _model_representation(conv, representation, parents, None)[0]
        frames = _generate_arrays(model, seed, n_frames, mode=mode, batch_size=batch_size,
                                  normalizer=normalizer, verbose=verbose, representation=rep,
                                  parents=conv.parents, constrain_bones=constrain_bones,
                                  sample=sample, temperature=temperature,
                                  random_state=random_state, labels=labels, path=path)
        if fix_feet:
            frames = _fix_feet(frames, seed, conv, None, conv.parents, conv.fps)
        return [_unseeded_motion(conv, f) for f in frames] if len(frames) > 1 else \
            _unseeded_motion(conv, frames[0])
    motion_seed = _is_motion_seed(seed)
    skeleton, fps, joint_layout = None, None, False
    if motion_seed:
        _require_conventions(conv, seed)
        prepared = prepare_seed(model, seed, start=start, up_axis=up_axis)
        seed, skeleton, fps = prepared.frames, prepared.skeleton, prepared.fps
    else:
        seed, joint_layout = _features_seed(model, conv, seed)
    representation, parents = _model_representation(conv, representation, parents, skeleton)
    frames = _generate_arrays(model, seed, n_frames, mode=mode, batch_size=batch_size,
                              normalizer=normalizer, verbose=verbose,
                              representation=representation, parents=parents,
                              constrain_bones=constrain_bones, sample=sample,
                              temperature=temperature, random_state=random_state, labels=labels,
                              path=path)
    if fix_feet:
        frames = _fix_feet(frames, seed, conv, skeleton, parents, fps)
    if not motion_seed:
        return to_joints(frames) if joint_layout else frames
    whole = np.concatenate([seed, frames]) if include_seed else frames
    return prepared.to_motion(whole, include_seed=include_seed)


def _unseeded_motion(conv: Any, frames: np.ndarray) -> Any:
    """A generated take without a seed as a Motion on the model's skeleton, at its fps."""
    from motionzoo.bvh import positions_to_bvh

    return positions_to_bvh(to_joints(np.asarray(frames, dtype=np.float64), conv.skeleton.n_joints),
                            conv.skeleton, None, frame_time=1.0 / float(conv.fps))


def _model_representation(conv: Any, representation: Any, parents: Any, skeleton: Any) -> tuple[Any, Any]:
    """The representation object and parents generation uses: the arguments, else the model's."""
    if isinstance(representation, str):
        from motionzoo.data.representation import make_representation

        sk = conv.skeleton if conv is not None and conv.skeleton is not None else skeleton
        representation = make_representation(representation, None if sk is None else sk.names,
                                              None if sk is None else sk.parents)
    elif representation is None and conv is not None:
        representation = conv.representation
    if parents is None:
        parents = conv.parents if conv is not None and conv.skeleton is not None else (
            None if skeleton is None else skeleton.parents)
    return representation, parents


def generate_chunks(
    model: Any,
    seed: Any,
    n_frames: int,
    *,
    chunk: int | None = None,
    mode: str = "auto",
    batch_size: int = 32,
    normalizer: Any = None,
    verbose: Any = "auto",
    representation: Any = None,
    parents: Any = None,
    constrain_bones: bool | None = None,
    sample: bool = False,
    temperature: float | None = None,
    random_state: Any = None,
    labels: Any = None,
    path: Any = None,
) -> Iterator[np.ndarray]:
    """:func:`generate` on an array seed, ``chunk`` frames at a time: for takes longer than memory.

    The parts continue one another exactly as one :func:`generate` call makes the take: the
    recurrent state (or the window) carries on between them, the bone projector
    (``constrain_bones``) runs on every frame, and a representation's root motion is integrated
    on from where the last part left it (to float64 rounding; a representation object other than
    :class:`motionzoo.data.representation.LocalRepresentation` is decoded in one part). Only one
    part of output is held at a time, so :func:`check_output_size` bounds the part, not the take.
    Everything is checked when this is called, before the first frame is generated; feet are not
    fixed (:func:`motionzoo.feet.fix_feet` needs whole contacts: use :func:`generate`).

    Args:
        model, seed, n_frames, mode, batch_size, normalizer, verbose, representation, parents,
            constrain_bones, sample, temperature, random_state, labels, path: as :func:`generate`
            with an array seed (a Motion / BVH seed: take its window with :func:`prepare_seed` first).
        chunk: frames per part (>= 1); default :data:`STREAM_CHUNK` (10,000).

    Returns:
        an iterator of float32 parts in the seed's layout: (N, k, 3J) for (N, T, 3J) seeds,
        (k, 3J) for one (T, 3J) window, (N, k, J, 3) / (k, J, 3) for joint-position seeds, in raw
        units; the k add up to ``n_frames``.

    Raises:
        ValueError: as :func:`generate`, at the call; :class:`GenerationDiverged` from the part
            in which frames become non-finite (its ``frames`` are that part).

    Example:
        >>> for part in generate_chunks(model, seed, 1_000_000, chunk=10_000):   # doctest: +SKIP
        ...     handle.write(part.tobytes())
    """
    from motionzoo.conventions import get_conventions

    conv = get_conventions(model)
    if normalizer is None and conv is not None:
        normalizer = conv.normalizer
    if _is_motion_seed(seed):
        raise ValueError("generate_chunks: the seed must be an array of global positions; take a "
                         "Motion / BVH seed's window with motionzoo.synthesis.prepare_seed(model, "
                         "seed).frames first")
    seed, joint_layout = _features_seed(model, conv, seed)
    representation, parents = _model_representation(conv, representation, parents, None)
    single = np.ndim(seed) == 2
    parts = _generate_chunks(model, seed, n_frames, chunk=STREAM_CHUNK if chunk is None else chunk,
                             mode=mode, batch_size=batch_size, normalizer=normalizer, verbose=verbose,
                             representation=representation, parents=parents,
                             constrain_bones=constrain_bones, sample=sample,
                             temperature=temperature, random_state=random_state, labels=labels,
                             path=path)
    next(parts)                                      # every check, before the first frame

    def shaped():
        for part in parts:
            part = part[0] if single else part
            yield to_joints(part) if joint_layout else part
    return shaped()


def _fix_feet(frames: np.ndarray, seed: np.ndarray, conv: Any, skeleton: Any, parents: Any,
              fps: float | None) -> np.ndarray:
    """``generate(..., fix_feet=True)``: feet locked in the generated frames, the seed as reference."""
    from motionzoo.feet import fix_feet

    sk = conv.skeleton if conv is not None and conv.skeleton is not None else skeleton
    fps = fps or (float(conv.fps) if conv is not None and conv.fps else None)
    if sk is None or fps is None:
        raise ValueError("generate: fix_feet=True needs the skeleton's joint names and frame rate: "
                         "use a model that carries its conventions or a Motion / BVH seed; found "
                         f"{'no skeleton' if sk is None else 'no fps'}")
    frames = np.asarray(frames)
    if frames.shape[-2] == 0:
        return frames
    seed = np.asarray(seed, dtype=np.float64)
    whole = np.concatenate([np.broadcast_to(seed, frames.shape[:-2] + seed.shape[-2:]), frames], axis=-2)
    up = getattr(conv, "up_axis", None) or "y"          # the model's frame (Y up in the data here)
    fixed = fix_feet(whole, sk.parents if parents is None else parents, sk.names, fps=fps, up=up,
                     reference=seed, keep_frames=seed.shape[-2])
    return fixed[..., seed.shape[-2]:, :].astype(frames.dtype)


def _is_motion_seed(seed: Any) -> bool:
    from motionzoo.bvh import Motion

    return isinstance(seed, (Motion, str, os.PathLike))


def _require_conventions(conv: Any, seed: Any) -> None:
    """A Motion / BVH seed needs the model's conventions: refuse one clearly without them."""
    from motionzoo.conventions import missing_conventions

    if conv is None:
        what = f"seed {seed}" if isinstance(seed, (str, os.PathLike)) else "a Motion seed"
        raise missing_conventions(
            "generate: the model", f"{what} must be put into the units, representation, joint "
            f"order and frame rate it was trained on, and only they say which (raw arrays in "
            f"the model's own units, (N, T, 3J), need none)")


def _model_input_shape(model: Any) -> tuple[int | None, int | None]:
    """``(window or None, features or None)`` the model's input declares, where it says."""
    dim = getattr(model, "input_dim", None)
    if isinstance(dim, int) and not isinstance(dim, bool):
        return None, dim
    try:
        shape = tuple(model.inputs[0].shape)
    except Exception:  # noqa: BLE001 - a subclassed or unbuilt model declares nothing
        return None, None
    if len(shape) != 3:
        return None, None
    return (None if shape[1] is None else int(shape[1])), (None if shape[2] is None else int(shape[2]))


def _features_seed(model: Any, conv: Any, seed: Any) -> tuple[Any, bool]:
    """An array seed as (N, T, 3J) / (T, 3J) features; ``(T, J, 3)`` and ``(N, T, J, 3)`` joint
    positions are converted (the second value says so, to return the same layout)."""
    arr = np.asarray(seed)
    if arr.ndim < 3 or arr.shape[-1] != 3:
        return seed, False
    if arr.ndim == 4:
        return to_features(arr, name="generate: seed"), True
    if arr.ndim != 3:
        return seed, False
    joints = conv.skeleton.n_joints if conv is not None and conv.skeleton is not None else None
    if joints is None and (conv is None or conv.representation is None):
        width = _model_input_shape(model)[1]
        joints = width // 3 if width is not None and width % 3 == 0 else None
    if joints is None or joints == 1:
        return seed, False
    if arr.shape[1] != joints:
        raise ValueError(f"generate: a seed of shape {arr.shape} fits neither layout: as (T, J, 3) "
                         f"joint positions it has {arr.shape[1]} joints, the model has {joints}; as "
                         f"(N, T, 3J) frames it has 3 values per frame, the model takes "
                         f"{3 * joints} (3 x {joints} joints)")
    return to_features(arr, name="generate: seed"), True


def seed_window(model: Any, seed: Any, *, start: int = 0,
                up_axis: str = "auto") -> tuple[np.ndarray, Any, float]:
    """The seed window a Motion / BVH seed gives ``model``, as :func:`generate` takes it.

    The seed's joints are taken by name in the order of the model's skeleton, resampled to the
    model's fps, turned into the model's up axis (see :func:`prepare_seed`), and ``window``
    frames are cut from frame ``start``.

    Args:
        model: a model, ideally carrying conventions (skeleton, fps, window, up axis).
        seed: a :class:`motionzoo.Motion` or a BVH path.
        start: first frame of the window (at the model's fps).
        up_axis: the seed's up axis: ``"auto"`` (detected from its skeleton), ``"y"``, ``"z"``
            or ``"x"``.

    Returns:
        ``(frames (T, 3J) float32 global positions, skeleton, fps)``: the skeleton and fps the
        generated motion is on (the model's; the seed's when the model carries none), in the
        model's axes. :func:`prepare_seed` also gives what writes results back in the seed's.

    Raises:
        ValueError: a missing file, a seed lacking the model's joints, a window that does
            not fit (the message names the seed and the valid starts), or an up axis that
            cannot be told (:class:`motionzoo.bvh.axes.UpAxisError`).

    Example:
        >>> frames, skeleton, fps = seed_window(model, "walk.bvh", start=30)  # doctest: +SKIP
    """
    sw = prepare_seed(model, seed, start=start, up_axis=up_axis)
    return sw.frames, sw.skeleton, sw.fps


class SeedWindow:
    """A seed window in the model's frame, and what writes results back in the seed's.

    Attributes:
        frames: (T, 3J) float32 positions of the window, the model's joints, fps and up axis.
        skeleton: the skeleton generation is on (the model's, else the seed's), model axes.
        fps: the model's frame rate.
        motion: the seed :class:`motionzoo.Motion` as read (its own axes and rate).
        up_axis: the seed's up axis (detected or given), e.g. ``"y"`` or ``"z"``.
        model_up_axis: the model's (``conventions.up_axis``, ``"y"`` without conventions).
        rotation: (3, 3) turning seed axes into the model's (identity when they agree).
        seed_frames: (T,) the seed's frame shown at each window frame (nearest in time).
    """

    def __init__(self, frames: np.ndarray, skeleton: Any, fps: float, motion: Any, up_axis: str,
                 model_up_axis: str, rotation: np.ndarray, seed_frames: np.ndarray) -> None:
        self.frames, self.skeleton, self.fps, self.motion = frames, skeleton, fps, motion
        self.up_axis, self.model_up_axis = up_axis, model_up_axis
        self.rotation, self.seed_frames = rotation, seed_frames

    @property
    def converted(self) -> bool:
        """Whether the seed's axes differ from the model's."""
        return not np.array_equal(self.rotation, np.eye(3))

    def to_seed_axes(self, positions: Any) -> np.ndarray:
        """Model-frame positions (..., 3J) or (..., J, 3) in the seed's axes."""
        from motionzoo.bvh.axes import rotate_positions

        return positions if not self.converted else rotate_positions(positions, self.rotation.T)

    @property
    def seed_skeleton(self) -> Any:
        """``skeleton`` with its offsets in the seed's axes (what a result is written on)."""
        from motionzoo.bvh.axes import rotate_skeleton

        return rotate_skeleton(self.skeleton, self.rotation.T)

    def reference(self, include_seed: bool = True) -> Any:
        """The seed as a rotation reference for frames that start with the window (all of its
        frames) or right after it (its last frame only), at the model's fps."""
        from motionzoo.bvh import Motion

        rows = self.seed_frames if include_seed else self.seed_frames[-1:]
        return Motion(self.motion.skeleton, self.motion.channels[rows], 1.0 / self.fps,
                      position_channels=self.motion.position_channels)

    def to_motion(self, positions: Any, include_seed: bool = False) -> Any:
        """Model-frame positions (F, 3J) as a Motion in the seed's axes, on the model's skeleton:
        the seed's rotations kept where positions leave them open, its rest OFFSET on joints that
        carry their own translation (:func:`motionzoo.bvh.ik.positions_to_bvh`)."""
        from motionzoo.bvh import positions_to_bvh

        pos = self.to_seed_axes(np.asarray(positions, dtype=np.float64))
        return positions_to_bvh(to_joints(pos, self.skeleton.n_joints), self.seed_skeleton, None,
                                frame_time=1.0 / self.fps, reference=self.reference(include_seed))


def prepare_seed(model: Any, seed: Any, *, start: int = 0, up_axis: str = "auto") -> SeedWindow:
    """The seed window of a Motion / BVH seed, in the model's frame (see :func:`seed_window`).

    The seed's up axis is detected from its own skeleton over the window's frames
    (:func:`motionzoo.bvh.axes.detect_up_axis`: spine and legs against the axes) unless given,
    and the window is turned into the model's up axis (``conventions.up_axis``); results go back
    into the seed's axes with :meth:`SeedWindow.to_motion` / :meth:`SeedWindow.to_seed_axes`.

    Args:
        model: a model, ideally carrying conventions (skeleton, fps, window, up axis).
        seed: a :class:`motionzoo.Motion` or a BVH path.
        start: first frame of the window (at the model's fps).
        up_axis: ``"auto"`` (detect), ``"y"``, ``"z"`` or ``"x"``: the seed's up axis.

    Returns:
        a :class:`SeedWindow`.

    Raises:
        ValueError: as :func:`seed_window`.

    Example:
        >>> sw = prepare_seed(model, "blender_export.bvh")                   # doctest: +SKIP
        >>> sw.up_axis, sw.model_up_axis                                      # doctest: +SKIP
        ('z', 'y')
    """
    from motionzoo.bvh import Motion, read_bvh
    from motionzoo.bvh.axes import resolve_up_axis, rotate_positions, up_rotation
    from motionzoo.bvh.compare import check_seed_skeleton
    from motionzoo.conventions import get_conventions
    from motionzoo.data.framerate import resample

    conv = get_conventions(model)

    if isinstance(seed, Motion):
        motion, label = seed, "seed Motion"
    else:
        path = Path(seed)
        if path.is_dir():
            raise ValueError(f"generate: seed {path}: expected a BVH file, found a directory")
        if not path.is_file():
            raise ValueError(f"generate: seed {path}: the BVH file does not exist")
        motion, label = read_bvh(path), f"seed {path}"
    skeleton = conv.skeleton if conv is not None and conv.skeleton is not None else motion.skeleton
    positions = motion.positions()
    seed_positions = positions
    names = list(motion.skeleton.names)
    if list(skeleton.names) != names:
        missing = [n for n in skeleton.names if n not in names]
        if missing:   # named as another family names them: the known families' map (as --joint-map auto)
            from motionzoo.data.joint_map import map_motion, map_to

            spec = map_to(motion.skeleton.names, skeleton.names)
            if spec is not None:
                motion = map_motion(motion, spec, label)
                names, missing = list(motion.skeleton.names), []
        if missing:
            from motionzoo.data.retarget import can_retarget

            carry = (" carry the seed over to the model's skeleton by bone directions "
                     "(motionzoo.retarget(seed, model), --retarget),"
                     if can_retarget(motion.skeleton.names, skeleton) else "")
            raise ValueError(
                f"generate: {label} has a different skeleton from the model's: it lacks joints "
                f"{missing[:5]}{' ...' if len(missing) > 5 else ''} (model: {skeleton.n_joints} "
                f"joints, seed: {motion.skeleton.n_joints}), also under the known families' names "
                f"(--joint-map auto, tried). Seed the model with a take of its own skeleton (a "
                f"preset's: motionzoo.presets.preset_seed(name)),{carry} rename the seed's joints "
                f"with a map of your own (motionzoo.data.joint_map.map_motion(seed, {{'old': 'new', "
                f"...}}), --joint-map map.yaml), or train a model on this skeleton (motionzoo train "
                f"ENTRY --data FILES)")
        positions = positions[:, [names.index(n) for n in skeleton.names]]
    if skeleton is not motion.skeleton:   # the model's hierarchy and bones, by joint name
        check_seed_skeleton(skeleton, motion.skeleton, f"generate: {label}", seed_positions=seed_positions)
    frames = to_features(positions).astype(np.float32)
    fps = float(conv.fps) if conv is not None and conv.fps else motion.fps
    if abs(fps - motion.fps) > 1e-3 * fps:   # the model's frame rate, as it was trained
        frames = resample(frames, motion.fps, fps)
    window = (conv.window if conv is not None and conv.window else None) \
        or getattr(model, "window", None) or len(frames)
    if len(frames) < window:
        raise ValueError(
            f"generate: {label} is shorter than the model's window: it has {len(frames)} frames at "
            f"{fps:g} fps, and the model takes a {window}-frame seed window; give a seed of at "
            f"least {window} frames ({window / fps:.2f} s)")
    if isinstance(start, bool) or int(start) != start or start < 0 or start + window > len(frames):
        raise ValueError(
            f"generate: {label} has {len(frames)} frames at {fps:g} fps; a {window}-frame seed "
            f"window starting at frame {start} does not fit (start must be in "
            f"0..{max(len(frames) - window, 0)})")
    start = int(start)
    frames = frames[start:start + window]
    rows = np.clip(np.rint((start + np.arange(len(frames))) * motion.fps / fps).astype(np.int64),
                   0, motion.n_frames - 1)
    model_up = getattr(conv, "up_axis", None) or "y"
    up = resolve_up_axis(up_axis, seed_positions[rows], motion.skeleton.parents, motion.skeleton.names,
                         target=model_up, label=f"generate: {label}")
    rotation = up_rotation(up, model_up)
    if not np.array_equal(rotation, np.eye(3)):
        frames = rotate_positions(frames, rotation).astype(np.float32)
    return SeedWindow(frames, skeleton, fps, motion, up, model_up, rotation, rows)


def _generate_arrays(
    model: Any,
    seed: np.ndarray,
    n_frames: int,
    *,
    mode: str = "auto",
    batch_size: int = 32,
    normalizer: Any = None,
    verbose: Any = "auto",
    representation: Any = None,
    parents: Any = None,
    constrain_bones: bool | None = None,
    sample: bool = False,
    temperature: float | None = None,
    random_state: Any = None,
    labels: Any = None,
    path: Any = None,
) -> np.ndarray:
    """:func:`generate` on array seeds with every convention given explicitly: the whole take in
    memory (bounded by :func:`check_output_size`), as one part of :func:`_generate_chunks`."""
    parts = _generate_chunks(model, seed, n_frames, chunk=None, mode=mode, batch_size=batch_size,
                             normalizer=normalizer, verbose=verbose, representation=representation,
                             parents=parents, constrain_bones=constrain_bones, sample=sample,
                             temperature=temperature, random_state=random_state, labels=labels,
                             path=path)
    shape = next(parts)                     # the output's (N, n_frames, 3J), once checked
    out = [part for part in parts]
    result = out[0] if len(out) == 1 else np.empty(shape, dtype=np.float32)
    return result[0] if np.ndim(seed) == 2 else result


def _generate_chunks(model, seed, n_frames, *, chunk, mode, batch_size, normalizer, verbose,
                     representation, parents, constrain_bones, sample=False, temperature=None,
                     random_state=None, labels=None, path=None):
    """The generation core: first the output shape (N, n_frames, 3J), then (N, k, 3J) float32 global
    frames, ``chunk`` frames at a time (None: all in one), continuing one another exactly: the
    recurrent state (or the window) of every seed batch lives on between the parts, and the root
    motion of a representation is integrated on from where the last part left it."""
    if mode not in MODES:
        raise ValueError(f"generate: mode must be one of {MODES}; found {mode!r}")
    if isinstance(n_frames, bool) or int(n_frames) != n_frames or n_frames < 0:
        raise ValueError(f"generate: n_frames must be an integer >= 0; found {n_frames!r}")
    n_frames = int(n_frames)
    if isinstance(batch_size, bool) or int(batch_size) != batch_size or batch_size < 1:
        raise ValueError(f"generate: batch_size must be an integer >= 1; found {batch_size!r}")
    batch_size = int(batch_size)
    if chunk is not None and (isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1):
        raise ValueError(f"generate: chunk must be an integer >= 1 frames; found {chunk!r}")
    draw = _sampler(model, sample, temperature, random_state)
    arr, _ = _check_seed(seed)
    schedule = label_schedule(model, labels, arr.shape[0] if arr.ndim == 3 else 1)
    if mode == "auto":
        mode = "stateful" if _supports_stateful(model) else "window"
    elif mode == "stateful" and not _supports_stateful(model):
        raise ValueError(
            f"generate: mode='stateful' needs a model with step(frame, states) and "
            f"get_initial_state(batch_size) (a motionzoo.models.MotionModel); "
            f"{type(model).__name__} has none. Use mode='window', which works with any "
            f"keras model mapping (B, T, 3J) to the next frame.")

    if constrain_bones is None:
        constrain_bones = bool(((getattr(model, "zoo_config", None) or {}).get("generation") or {})
                               .get("constrain_bones", False))
    global_dim = arr.shape[-1]
    follower = None if path is None else _path_follower(model, path, representation, arr, normalizer)
    anchor = None
    if representation is not None:
        arr, anchor = representation.encode(arr)
    n_seeds, length, dim = arr.shape
    _check_input_shape(model, arr.shape, global_dim, representation)
    projector = None
    if constrain_bones:
        projector = _projector(arr, representation, parents, normalizer, dim)
    carry = None if representation is None else _RootCarry(representation, arr, anchor)
    if carry is not None and not carry.exact:
        chunk = None                 # a representation this module cannot continue: one part
    if normalizer is not None:
        arr = normalizer.transform(arr)
    arr = np.ascontiguousarray(arr, dtype=np.float32)
    chunk = n_frames if chunk is None else min(int(chunk), n_frames)
    check_output_size(chunk, n_seeds, max(dim, global_dim))
    yield (n_seeds, n_frames, global_dim)
    if n_frames == 0 or n_seeds == 0:
        return

    n_batches = -(-n_seeds // batch_size)
    per_frame = length if mode == "window" else 1
    work = n_batches * (n_frames * per_frame + (length if mode == "stateful" else 0))
    show = _resolve_verbose(verbose, work)
    progbar = (keras.utils.Progbar(n_batches * n_frames, verbose=show, unit_name="frame")
               if show else None)
    run = _window_frames if mode == "window" else _stateful_frames
    runners = []
    with _no_grad():
        for start in range(0, n_seeds, batch_size):
            x = ops.convert_to_tensor(arr[start:start + batch_size])
            rows = slice(start, start + batch_size)
            post = _identity if projector is None else projector.select(rows)
            if follower is not None:   # steer first; the bone projection keeps the root channels
                post = _then(follower.select(rows), post)
            batch_labels = None if schedule is None else _BatchLabels(model, schedule, rows)
            runners.append(run(model, x, post, draw, batch_labels))
    done = 0
    for first in range(0, n_frames, chunk):
        k = min(chunk, n_frames - first)
        result = np.empty((n_seeds, k, dim), dtype=np.float32)
        with _no_grad():
            for b, runner in enumerate(runners):
                frames = []
                for _ in range(k):
                    frames.append(next(runner))
                    done += 1
                    if progbar is not None:
                        progbar.update(done)
                # one device -> host transfer per batch and part
                result[b * batch_size:(b + 1) * batch_size] = ops.convert_to_numpy(ops.stack(frames, axis=1))
        if normalizer is not None:
            result = np.asarray(normalizer.inverse_transform(result), dtype=np.float32)
        if carry is not None:
            result = np.ascontiguousarray(carry.decode(result), dtype=np.float32)
        bad = ~np.isfinite(result).all(axis=-1)                     # (N, k)
        if bad.any():
            sample, frame = np.unravel_index(int(np.flatnonzero(bad.reshape(-1))[0]), bad.shape)
            at = first + int(bad.any(axis=0).argmax())
            raise GenerationDiverged(
                f"generate: the model's output became NaN or infinite at generated frame {at} "
                f"(sequence {int(sample)} at frame {first + int(frame)}); nothing after it is motion. "
                f"Train longer or with a lower learning rate, or check the model",
                frame=at, frames=result[0] if np.ndim(seed) == 2 else result)
        yield result


def _then(first, second):
    """The post hook that applies ``first``, then ``second``."""
    if second is _identity:
        return first
    return lambda y: second(first(y))


def _path_follower(model: Any, path: Any, representation: Any, seed: np.ndarray, normalizer: Any):
    """The :class:`motionzoo.control.PathFollower` of ``generate(..., path=)`` for global seeds
    (N, T, 3J): its turns at most 3 rad/s at the model's frame rate."""
    from motionzoo.control import PathFollower, RootPath, parse_path, seed_start
    from motionzoo.conventions import get_conventions

    if isinstance(path, str):
        path = parse_path(path)
    elif not isinstance(path, RootPath):
        path = RootPath.from_waypoints(path)
    conv = get_conventions(model)
    fps = float(conv.fps) if conv is not None and conv.fps else 30.0
    cm = conv.cm_per_unit if conv is not None and conv.cm_per_unit else 1.0
    if representation is None or not hasattr(representation, "kept"):
        PathFollower(path, representation, np.zeros((1, 2)), np.zeros(1))   # raises PathError
    position, yaw = seed_start(representation, seed)
    return PathFollower(path, representation, position, yaw, normalizer=normalizer,
                        cm_per_unit=cm, max_turn=3.0 / fps, fps=fps)


def _is_schedule(labels: Any) -> bool:
    return (isinstance(labels, (list, tuple)) and len(labels) > 0
            and all(isinstance(e, (list, tuple)) and len(e) == 2 and isinstance(e[1], dict) for e in labels))


def label_schedule(model: Any, labels: Any, n_seeds: int) -> list[tuple[int, np.ndarray]] | None:
    """``generate``'s ``labels=`` as a schedule: ``[(start frame, (n_seeds, F) label ids), ...]``,
    or None for an unconditioned model given no labels.

    Raises:
        motionzoo.data.labels.LabelError: (a ValueError) labels for an unconditioned model, none
            for a conditioned one, an unknown field or label (naming the labels the model knows),
            or a schedule whose frames do not start at 0 and increase.

    Example:
        >>> label_schedule(model, [(0, {"content": "walk", "style": "normal"}),
        ...                        (300, {"content": "run", "style": "normal"})], 1)  # doctest: +SKIP
        [(0, array([[14, 8]])), (300, array([[10, 8]]))]
    """
    from motionzoo.data.labels import LabelError
    from motionzoo.models.conditioning import check_schedule_frames

    cond = getattr(model, "conditioning", None)
    if cond is None:
        if labels is not None:
            raise LabelError(f"generate: labels= asks for a motion, and model "
                             f"{getattr(model, 'name', type(model).__name__)!r} is not conditioned on "
                             f"labels; use a conditioned entry (e.g. lstm3_long_small_cond) or leave "
                             f"labels out")
        return None
    if _is_schedule(labels):
        starts = check_schedule_frames([start for start, _ in labels])
        return [(start, cond.ids(part, n_seeds, "generate: labels")) for start, (_, part)
                in zip(starts, labels)]
    return [(0, cond.ids(labels, n_seeds, "generate: labels"))]


def neutral_seed(model: Any, labels: Any) -> np.ndarray:
    """The seed ``generate(model, None, n, labels=...)`` starts from: per sequence, the training
    data's neutral pose of its (first) labels held for one window, moving at the labels' mean
    root velocity; (N, window, 3J) raw global positions, N = the number of label rows.

    Raises:
        LabelError: the model is not conditioned, or has no poses (not fitted on data).
        ConventionsError: the model carries no conventions.
    """
    from motionzoo.conventions import get_conventions
    from motionzoo.data.labels import LabelError

    cond = getattr(model, "conditioning", None)
    if cond is None:
        raise LabelError("generate: seed=None starts from the neutral pose of the requested labels; "
                         f"model {getattr(model, 'name', type(model).__name__)!r} is not conditioned "
                         f"on labels: give a seed")
    conv = get_conventions(model)
    _require_conventions(conv, "seed=None")
    first = labels[0][1] if _is_schedule(labels) else labels
    n = 1
    if isinstance(first, dict):
        n = max([len(v) for v in first.values() if not isinstance(v, str) and np.ndim(v) == 1] or [1])
    frames = cond.neutral_frame(cond.ids(first, n, "generate: labels"))          # (N, D) raw
    window = int(conv.window or getattr(model, "window", None) or 1)
    feats = np.repeat(frames[:, None], window, axis=1)
    rep = conv.representation
    if rep is None:
        return feats.astype(np.float32)
    fixed = np.asarray(cond.poses.get("fixed") or np.zeros(3 * len(rep.fixed)), dtype=np.float64)
    anchor = np.concatenate([np.zeros((n, 3)), np.broadcast_to(fixed, (n, fixed.size))], axis=1)
    return rep.decode(feats, anchor).astype(np.float32)


def _sampler(model: Any, sample: Any, temperature: Any, random_state: Any):
    """The FrameSampler ``sample=True`` feeds back, or None; every argument checked."""
    from motionzoo.models.heads import FrameSampler, check_temperature, make_generator

    if not isinstance(sample, (bool, np.bool_)):
        raise ValueError(f"generate: sample must be True or False; found {sample!r}")
    if temperature is None:   # the recipe's own, where it has one
        temperature = ((getattr(model, "zoo_config", None) or {}).get("generation") or {}).get(
            "temperature", 1.0)
    check_temperature(temperature)
    if not sample:
        make_generator(random_state)   # a malformed random_state is refused either way
        return None
    head = getattr(model, "output_distribution", None)
    if head is None:
        raise ValueError(
            f"generate: sample=True draws from a stochastic output head, and model "
            f"{getattr(model, 'name', type(model).__name__)!r} has none (its head predicts one "
            f"frame). Build a model with one, e.g. motionzoo.build(name, output_head='gaussian') "
            f"or output_head='mdn', mixtures=5 (architecture: {{output_head: gaussian}} in a zoo "
            f"entry, as lstm3_long_small_gauss), and train it; or leave sample=False")
    return FrameSampler(head, temperature, random_state)


class _RootCarry:
    """Decodes a representation's features part by part as one decode of the whole take would.

    :meth:`LocalRepresentation.decode` integrates the root motion (facing and ground position)
    from the anchor of its first frame; a part is decoded from the last frame before it with the
    anchor integrated up to that frame (the same sums, continued). Another representation
    object is decoded in one part (``exact`` False: the generation is not split).
    """

    def __init__(self, representation: Any, seed_features: np.ndarray, anchor: np.ndarray) -> None:
        from motionzoo.data.representation import LocalRepresentation

        self.rep, self.prev, self.anchor = representation, seed_features, anchor
        self.exact = type(representation) is LocalRepresentation

    def decode(self, features: np.ndarray) -> np.ndarray:
        window = np.concatenate([self.prev, features], axis=1)
        whole = self.rep.decode(window, self.anchor)
        out = whole[:, self.prev.shape[1]:]
        if self.exact:
            self.anchor = self._anchor_at_end(window)
            self.prev = window[:, -1:]
        return out

    def _anchor_at_end(self, f: np.ndarray) -> np.ndarray:
        """The anchor of ``f``'s last frame: decode's facing and ground sums up to it."""
        from motionzoo.data.representation import _rotate

        nk = len(self.rep.kept)
        f = np.asarray(f, dtype=np.float64)
        va, vb, turn = f[..., 3 * nk], f[..., 3 * nk + 1], f[..., 3 * nk + 2].copy()
        turn[..., 0] = 0.0
        yaw = self.anchor[..., 2:3] + np.cumsum(turn, axis=-1)
        wa, wb = _rotate(va[..., 1:], vb[..., 1:], yaw[..., :-1], inverse=True)
        anchor = np.array(self.anchor, dtype=np.float64)
        anchor[..., 0] += np.cumsum(wa, axis=-1)[..., -1]
        anchor[..., 1] += np.cumsum(wb, axis=-1)[..., -1]
        anchor[..., 2] = yaw[..., -1]
        return anchor


def _check_input_shape(model: Any, shape: tuple, global_dim: int, representation: Any) -> None:
    """Refuse seed frames the model cannot take, before it runs (not a backend shape error)."""
    from motionzoo.conventions import get_conventions, missing_conventions

    window, dim = _model_input_shape(model)
    if (dim is None or dim == shape[2]) and (window is None or window == shape[1]):
        return
    if dim is not None and dim != shape[2]:
        enc = "" if representation is None else f" ({global_dim} global values encoded)"
        joints = f" = 3 x {dim // 3} joints" if dim % 3 == 0 and representation is None else ""
        found = (f"the model takes {dim} values per frame{joints}, the seed has "
                 f"{shape[2]}{enc}; seeds are (N, T, 3J) or (T, 3J) joint-major positions, or "
                 f"(T, J, 3) / (N, T, J, 3)")
    else:
        found = f"the model takes {window}-frame windows, the seed has {shape[1]} frames"
    if get_conventions(model) is None:
        raise missing_conventions(f"generate: {found}. The model", "an array seed is fed to it "
                                  "as it is, so it must be in the model's own units and layout")
    raise ValueError(f"generate: {found}")


# bytes per generated value held at once: the float32 result, its global decoding and the
# float64 positions a BVH/GIF writer makes of it
_BYTES_PER_VALUE = 4 + 4 + 8


def available_memory() -> int:
    """Bytes of memory available to this process now (``MemAvailable``; the total elsewhere)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 1 << 62


def check_output_size(n_frames: int, n_seeds: int, n_features: int) -> None:
    """Refuse, before anything is generated, an output that cannot fit in memory.

    Raises:
        ValueError: naming the size needed, the memory available and the most frames that fit.
    """
    per_frame = n_seeds * n_features * _BYTES_PER_VALUE
    need, have = n_frames * per_frame, available_memory()
    if per_frame and need > have:
        raise ValueError(f"generate: {n_frames:,} frames of {n_seeds} seed(s) x {n_features} values "
                         f"need about {need / 2**30:,.1f} GiB; {have / 2**30:.1f} GiB of memory is "
                         f"available, so at most {have // per_frame:,} frames fit: ask for fewer "
                         f"frames, or write a .bvh / .npz, which is generated and written in parts "
                         f"(motionzoo.synthesis.generate_chunks)")


def disk_free(folder: str | os.PathLike) -> int:
    """Bytes free on the file system that holds ``folder``."""
    import shutil

    return int(shutil.disk_usage(folder).free)


def check_disk_space(path: str | os.PathLike, n_frames: int, bytes_per_frame: int) -> None:
    """Refuse, before anything is generated, a file written in parts that cannot fit on its disk.

    Args:
        path: the file to write (its folder's file system is checked).
        n_frames: frames to write.
        bytes_per_frame: about how many bytes one frame takes in the file.

    Raises:
        ValueError: naming the file, the size needed, the space free and the most frames that fit.

    Example:
        >>> check_disk_space("long.npz", 10**6, 66 * 4)                    # doctest: +SKIP
    """
    folder = Path(path).parent if str(Path(path).parent) else Path(".")
    need, have = int(n_frames) * int(bytes_per_frame), disk_free(folder)
    if bytes_per_frame and need > have:
        raise ValueError(f"generate: {path}: {int(n_frames):,} frames take about {need / 2**30:,.1f} GiB "
                         f"in the file; {have / 2**30:.1f} GiB is free in {folder}, so at most "
                         f"{have // int(bytes_per_frame):,} frames fit: ask for fewer frames or "
                         f"write elsewhere")


class GenerationDiverged(ValueError):
    """Generated frames became NaN or infinite.

    Attributes:
        frame: the first generated frame (0-based) at which any sequence is non-finite.
        frames: the generated array, non-finite values included (for diagnosis; never write it).
    """

    def __init__(self, message: str, *, frame: int, frames: np.ndarray):
        super().__init__(message)
        self.frame = frame
        self.frames = frames


def _projector(features: np.ndarray, representation: Any, parents: Any, normalizer: Any, dim: int):
    """The bone projector of ``generate(constrain_bones=True)`` for raw seed ``features``."""
    from motionzoo.bones import BoneProjector

    if representation is not None:
        parents = representation.kept_parents
    elif parents is None:
        raise ValueError("generate: constrain_bones=True needs parents= (the (J,) parent of "
                         "every joint) or a representation that knows them")
    parents = np.asarray(parents, dtype=np.int64)
    if 3 * len(parents) > dim:
        raise ValueError(f"generate: parents name {len(parents)} joints but frames have {dim} values")
    affine = None
    if normalizer is not None:
        zeros = np.zeros((1, dim))
        shift = np.asarray(normalizer.transform(zeros), dtype=np.float64).reshape(-1)
        scale = np.asarray(normalizer.transform(zeros + 1.0), dtype=np.float64).reshape(-1) - shift
        affine = (scale, shift)
    return BoneProjector(parents, features, affine)


def save_npz(
    path: str | os.PathLike,
    positions: np.ndarray,
    *,
    fps: float,
    joint_names: Sequence[str] | None = None,
    parents: Sequence[int] | None = None,
    seed_frames: int = 0,
    cm_per_unit: float | None = None,
) -> Path:
    """Save generated (or any) joint positions as a ``.npz`` file, atomically.

    The file holds ``positions`` float32 (..., F, J, 3) (joint-major features are
    reshaped, so (N, F, 3J) becomes (N, F, J, 3)), ``fps``, ``seed_frames`` (how many
    leading frames of each sequence are seed rather than generated), and when given
    ``joint_names`` (J,), ``parents`` (J,) and ``cm_per_unit``. It is written to a
    temporary file next to ``path`` and renamed, so a failed write never leaves a
    half file. Read it back with :func:`load_npz` or ``numpy.load``.

    Args:
        path: destination; ``.npz`` is not appended.
        positions: (F, J, 3), (F, 3J), (N, F, J, 3) or (N, F, 3J) positions.
        fps: frames per second (> 0).
        joint_names: optional joint names, one per joint.
        parents: optional parent index per joint (-1 for the root).
        seed_frames: number of leading seed frames in each sequence (0 = all generated).
        cm_per_unit: optional unit scale (centimetres per position unit).

    Returns:
        The path written.

    Example:
        >>> frames = generate(model, seeds, 400)                          # doctest: +SKIP
        >>> save_npz("gen.npz", frames, fps=120, parents=ds.parents)      # doctest: +SKIP
    """
    pos = np.asarray(positions)
    if not np.issubdtype(pos.dtype, np.number):
        raise ValueError(f"save_npz: positions must be numeric; found dtype {pos.dtype}")
    n_joints = None
    if joint_names is not None:
        n_joints = len(joint_names)
    elif parents is not None:
        n_joints = len(parents)
    if pos.ndim >= 3 and pos.shape[-1] == 3 and (n_joints is None or pos.shape[-2] == n_joints):
        if pos.ndim not in (3, 4):
            raise ValueError(f"save_npz: positions must be (F, J, 3) or (N, F, J, 3); "
                             f"found shape {pos.shape}")
    elif pos.ndim in (2, 3) and pos.shape[-1] % 3 == 0:
        pos = to_joints(pos)
    else:
        raise ValueError(f"save_npz: positions must be (..., F, J, 3) or (..., F, 3J); "
                         f"found shape {pos.shape}")
    if n_joints is not None and pos.shape[-2] != n_joints:
        raise ValueError(f"save_npz: positions have {pos.shape[-2]} joints but "
                         f"joint_names/parents name {n_joints}")
    if not np.isfinite(pos).all():
        raise ValueError(f"save_npz: positions contain NaN or infinity (first at frame "
                         f"{int(np.argwhere(~np.isfinite(pos))[0][-3])}); not writing {path}")
    data = {"positions": pos.astype(np.float32),
            **_npz_meta("save_npz", pos.shape[-3], pos.shape[-2], fps=fps, joint_names=joint_names,
                        parents=parents, seed_frames=seed_frames, cm_per_unit=cm_per_unit)}
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        np.savez(fh, **data)
    return path


def _npz_meta(who: str, n_frames: int, n_joints: int, *, fps: float, joint_names: Any, parents: Any,
              seed_frames: int, cm_per_unit: Any) -> dict[str, np.ndarray]:
    """The arrays a generated ``.npz`` holds beside ``positions``, checked."""
    if not (fps > 0):
        raise ValueError(f"{who}: fps must be > 0; found {fps!r}")
    if joint_names is not None and len(joint_names) != n_joints:
        raise ValueError(f"{who}: positions have {n_joints} joints but joint_names name {len(joint_names)}")
    if not 0 <= int(seed_frames) <= n_frames:
        raise ValueError(f"{who}: seed_frames must be in [0, {n_frames}]; found {seed_frames!r}")
    data: dict[str, np.ndarray] = {"fps": np.float64(fps), "seed_frames": np.int64(seed_frames)}
    if joint_names is not None:
        data["joint_names"] = np.asarray([str(n) for n in joint_names], dtype=str)
    if parents is not None:
        par = np.asarray(parents, dtype=np.int64)
        if par.shape != (n_joints,):
            raise ValueError(f"{who}: parents must have one entry per joint "
                             f"({n_joints}); found shape {par.shape}")
        data["parents"] = par
    if cm_per_unit is not None:
        from motionzoo.metrics import check_scale

        data["cm_per_unit"] = np.float64(check_scale(cm_per_unit, who, "cm_per_unit"))
    return data


def save_npz_chunks(
    path: str | os.PathLike,
    chunks: Iterable[np.ndarray],
    n_frames: int,
    n_joints: int,
    *,
    fps: float,
    joint_names: Sequence[str] | None = None,
    parents: Sequence[int] | None = None,
    seed_frames: int = 0,
    cm_per_unit: float | None = None,
) -> Path:
    """:func:`save_npz` for one sequence that comes in parts, holding one part at a time.

    The ``positions`` member (float32 (n_frames, J, 3)) is written as a ``.npy`` whose header
    announces the final shape, then each part's bytes as it comes, inside a zip written member
    by member: the file is the one :func:`save_npz` writes for the whole take (:func:`load_npz`
    and ``numpy.load`` read it alike). The write is atomic: an exception from a part, a
    non-finite value, or parts that do not add up to ``n_frames`` leave no file behind.

    Args:
        path: destination.
        chunks: parts of (k, 3J) or (k, J, 3) positions, in order.
        n_frames: the frames the parts add up to.
        n_joints: J.
        fps, joint_names, parents, seed_frames, cm_per_unit: as :func:`save_npz`.

    Returns:
        The path written.

    Example:
        >>> save_npz_chunks("long.npz", generate_chunks(model, seed, 10**6), 10**6, 22,
        ...                 fps=30)                                           # doctest: +SKIP
    """
    import zipfile

    n_frames, n_joints = int(n_frames), int(n_joints)
    meta = _npz_meta("save_npz", n_frames, n_joints, fps=fps, joint_names=joint_names,
                     parents=parents, seed_frames=seed_frames, cm_per_unit=cm_per_unit)
    path = Path(path)
    header = {"descr": np.lib.format.dtype_to_descr(np.dtype("<f4")), "fortran_order": False,
              "shape": (n_frames, n_joints, 3)}
    with atomic_open(path, "wb") as fh, zipfile.ZipFile(fh, "w", allowZip64=True) as zf:
        with zf.open("positions.npy", "w", force_zip64=True) as member:
            np.lib.format.write_array_header_1_0(member, header)
            done = 0
            for part in chunks:
                part = np.asarray(part)
                if not np.issubdtype(part.dtype, np.number) or part.size % (3 * n_joints):
                    raise ValueError(f"save_npz: a part of shape {part.shape} is not (k, {3 * n_joints}) "
                                     f"or (k, {n_joints}, 3) positions; not writing {path}")
                part = part.astype("<f4").reshape(-1, n_joints, 3)
                if not np.isfinite(part).all():
                    raise ValueError(f"save_npz: positions contain NaN or infinity (first at frame "
                                     f"{done + int(np.argwhere(~np.isfinite(part))[0][0])}); not "
                                     f"writing {path}")
                if done + len(part) > n_frames:
                    raise ValueError(f"save_npz: the parts hold more than the {n_frames} frames "
                                     f"announced; not writing {path}")
                member.write(part.tobytes())
                done += len(part)
            if done != n_frames:
                raise ValueError(f"save_npz: the parts hold {done} frames, {n_frames} were "
                                 f"announced; not writing {path}")
        for name, value in meta.items():
            with zf.open(f"{name}.npy", "w") as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
    return path


def load_npz(path: str | os.PathLike) -> dict[str, Any]:
    """Read a file written by :func:`save_npz` into a dict of plain values.

    Returns:
        ``{"positions": float32 (..., F, J, 3), "fps": float, "seed_frames": int}``
        plus ``"joint_names"`` (list[str]), ``"parents"`` (int64 array) and
        ``"cm_per_unit"`` (float) when saved.
    """
    with np.load(path, allow_pickle=False) as f:
        if "positions" not in f or "fps" not in f:
            raise ValueError(f"load_npz: {path} has no 'positions'/'fps' arrays; "
                             f"found {sorted(f.files)}")
        out: dict[str, Any] = {
            "positions": f["positions"],
            "fps": float(f["fps"]),
            "seed_frames": int(f["seed_frames"]) if "seed_frames" in f else 0,
        }
        if "joint_names" in f:
            out["joint_names"] = [str(n) for n in f["joint_names"]]
        if "parents" in f:
            out["parents"] = f["parents"]
        if "cm_per_unit" in f:
            out["cm_per_unit"] = float(f["cm_per_unit"])
    return out
