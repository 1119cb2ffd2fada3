"""Running an evaluation: :func:`evaluate_models` generates from the same seeds with every model, scores all.

The steps are the package's other modules: seeds and truths (:mod:`~motionzoo.evaluation.seeds`),
scoring (:mod:`~motionzoo.evaluation.scoring`), the table's rows
(:mod:`~motionzoo.evaluation.columns`) and the report (:mod:`~motionzoo.evaluation.report`).
"""
from __future__ import annotations

import warnings
from typing import Any, Mapping, Sequence

import numpy as np

from motionzoo import metrics
from motionzoo.evaluation.columns import GROUND_TRUTH, link_names, table_row
from motionzoo.evaluation.report import EvaluationReport
from motionzoo.evaluation.scoring import HORIZONS_MS, RETENTION_BLOCK, score_motion
from motionzoo.evaluation.seeds import resolve_bones, resolve_data, resolve_feet

__all__ = ["evaluate_models"]


def _unpack_entry(entry: Any, normalizer: Any, representation: Any,
                  explicit_normalizer: Any = None) -> tuple[Any, Any, Any]:
    """``model`` or ``(model, normalizer)`` or ``(model, normalizer, representation)``.

    A model that carries its conventions uses its own normaliser and representation; a tuple
    for such a model still wins, with a DeprecationWarning (tuples go away next release).
    """
    from motionzoo.conventions import get_conventions

    if isinstance(entry, tuple):
        if len(entry) not in (2, 3):
            raise ValueError(f"evaluate_models: a model entry tuple is (model, normalizer[, "
                             f"representation]); found {len(entry)} items")
        conv = get_conventions(entry[0])
        if conv is not None:
            warnings.warn("evaluate_models: (model, normalizer[, representation]) tuples are no "
                          "longer needed, the model carries its own (model.conventions); the "
                          "tuple's are used for now, and tuples go away in the next release",
                          DeprecationWarning, stacklevel=3)
        if len(entry) == 2:
            return entry[0], entry[1], representation if conv is None else conv.representation
        return entry
    if get_conventions(entry) is not None:
        return entry, explicit_normalizer, None    # generate uses the model's own
    return entry, normalizer, representation


def _check_skeleton(name: str, model: Any, joint_names: Sequence[str] | None) -> None:
    """Refuse test data whose joints are not the model's, by name and order (a model that
    carries its skeleton): its frames would be read as other joints, or fail in its layers."""
    conv = getattr(model, "conventions", None)
    skeleton = getattr(conv, "skeleton", None)
    if skeleton is None or joint_names is None or list(skeleton.names) == list(joint_names):
        return
    from motionzoo.data.sources import _short_list

    names = list(skeleton.names)
    missing = [n for n in names if n not in joint_names]
    found = (f"{len(missing)} of the model's are not in them ({_short_list(missing, 5, 0)}): another "
             f"skeleton. Evaluate it on takes of its own skeleton" if missing else
             "the same joints in another order or with more")
    raise ValueError(
        f"evaluate_models: model {name!r} takes {len(names)} joints ({_short_list(names, 5, 0)}); the "
        f"test data have {len(joint_names)} ({_short_list(joint_names, 5, 0)}): {found}; read them "
        f"with the model's joints, MotionSequence(files, joints=model.conventions.skeleton.names"
        f"{', joint_map=...' if missing else ''})")


def evaluate_models(
    models: Mapping[str, Any],
    test_data: Any,
    n_frames: int = 400,
    n_seeds: int = 500,
    mode: str = "auto",
    batch_size: int = 32,
    cm_per_unit: float | None = None,
    energy_threshold: float | None = None,
    *,
    normalizer: Any = None,
    verbose: Any = "auto",
    truth_frames: int | None = None,
    fps: float | None = None,
    horizons_ms: Sequence[int] = HORIZONS_MS,
    retention_block: int = RETENTION_BLOCK,
    bones: Any = "rigid",
    feet: Any = "auto",
    up: Any = "y",
    classifier: Any = None,
    labels: Mapping[str, Sequence[str]] | None = None,
    sample: bool = False,
    temperature: float | None = None,
    random_state: Any = 0,
) -> EvaluationReport:
    """Generate from the same seeds with every model and score them next to ground truth.

    Args:
        models: name -> model (a ``keras.Model``; see :func:`motionzoo.synthesis.generate`);
            a model that carries its conventions (``motionzoo.load``, ``train_run``) uses its
            own normaliser and representation. Deprecated (DeprecationWarning for such models,
            kept for one release): name -> ``(model, normalizer)`` for models trained with their
            own normaliser, or
            name -> ``(model, normalizer, representation)`` when a model also has its own frame
            representation (a dataset's ``representation_``; None for global positions). The
            seeds are always global positions; each model's are encoded for it.
        test_data: a ``MotionSequence`` (seeds from ``test_data.seeds(n_seeds, truth_frames)``,
            skeleton, normaliser, ``fps`` and ``cm_per_unit`` from it) or a tuple
            ``(seed (N, T, 3J), truth (N, F>=truth_frames, 3J), parents[, joint_names])`` in raw units.
        n_frames: frames generated per seed (the paper: 400).
        n_seeds: seed windows (the paper: 500); fewer when the data has fewer.
        mode: generation scheme: ``"auto"`` (the default) picks per model, ``"stateful"``
            (fast, zoo models) or ``"window"`` (the paper's, any model).
        batch_size: seeds generated together.
        cm_per_unit: centimetres per position unit; default the dataset's, else 1.
        energy_threshold: when given, the table also has ``IJV_above`` (IJV_avg over the samples
            whose energy exceeds it, in the same cm^2 units as Energy_avg) and ``kept``.
        normalizer: overrides the dataset's normaliser (the one the models were trained with).
        verbose: passed to ``generate``.
        truth_frames: frames of real continuation needed after each seed (default ``n_frames``).
            Shorter truths let short takes qualify (Bandai-Namco: median 140 frames at 30 fps,
            so 400-frame truths rarely exist); generation still makes ``n_frames``, the ground
            truth row is scored on the ``truth_frames`` it has, and position errors beyond it
            are NaN.
        fps: frame rate for the position-error horizons; default the dataset's, else 120
            (``settings["fps_known"]`` says which).
        horizons_ms: position-error horizons (columns ``err_<ms>ms``).
        retention_block: frames per retention block.
        bones: links IJV counts: ``"rigid"`` (default; links of constant length in the seeds
            and truths), ``"all"`` (every joint with a parent, the behaviour before), or a bool
            (J,) mask / joint indices.
        feet: foot joints for the columns ``foot_skate``, ``contact_share``, ``penetration`` and
            ``below_ground`` (:mod:`motionzoo.feet`): ``"auto"`` (default) finds them by name and
            leaves the columns out when the rig has none (``settings["feet"]`` is then None);
            names or indices to give them; None for no foot columns.
        up: the up axis of the positions (``"y"``), for the foot figures.
        classifier: a motion classifier (a :class:`~motionzoo.models.classifier.MotionClassifier`,
            e.g. ``motionzoo.load(a classifier_gru run or preset)``, a Run of one or its
            ``.keras`` file)
            to add the recognition columns (:mod:`motionzoo.evaluation.recognition`):
            ``acc_<field>``, ``fid``, ``diversity``, ``multimodality_<field>``. The requested
            label of a seed's takes is the label of the file the seed comes from (the models
            continue seeds); ``test_data`` must then be a MotionSequence of files the
            classifier's labels name, at its frame rate. The sample counts and caps are in
            ``settings["recognition"]``.
        labels: ``{field: [label per seed]}`` that conditioned models (``model.conditioned``) are
            asked for; default the labels of the takes the seeds come from (a labelled
            MotionSequence). Unconditioned models ignore them.
        sample, temperature, random_state: models with a stochastic output head generate by
            drawing each frame (``generate(..., sample=True, temperature=, random_state=)``;
            temperature None: each model's ``generation.temperature``); models without one
            generate as before. ``settings["sampled"]`` names the models that drew.

    Returns:
        An :class:`EvaluationReport`; rows are the models in order, then ``"ground truth"``.

    Example:
        >>> report = evaluate_models({"LSTM1": m1, "LSTM3": m3}, test_ds, n_frames=400)  # doctest: +SKIP
        >>> report.table["LSTM3"]["IJV_avg"], report.table["LSTM3"]["err_400ms"]        # doctest: +SKIP
        (0.94, 7.1)
        >>> report.settings["non_rigid_links"]            # Bandai-Namco      # doctest: +SKIP
        ['Hips']
    """
    from motionzoo.synthesis import GenerationDiverged, generate  # late: keeps the import light

    if not models:
        raise ValueError("evaluate_models: models is empty; expected a dict name -> model")
    if GROUND_TRUTH in models:
        raise ValueError(f"evaluate_models: {GROUND_TRUTH!r} is reserved for the real continuation")
    horizons = [int(h) for h in horizons_ms]
    for h in horizons:
        metrics.horizon_frame(h, 1000.0)                # validates (> 0) before any generation
    if isinstance(retention_block, bool) or int(retention_block) != retention_block or retention_block < 2:
        raise ValueError(f"evaluate_models: retention_block must be an integer >= 2, "
                         f"found {retention_block!r}")
    known_cm = cm_per_unit is not None or getattr(test_data, "cm_per_unit", None) is not None
    data = resolve_data(test_data, n_seeds, n_frames, cm_per_unit=cm_per_unit, normalizer=normalizer,
                        truth_frames=truth_frames, fps=fps)
    if labels is not None:
        data.labels = {f: list(v) for f, v in labels.items()}
    mask, bones_how = resolve_bones(bones, data)
    counted = np.flatnonzero(mask)
    left_out = np.flatnonzero((data.parents >= 0) & ~mask)
    cm = data.cm_per_unit
    ref = metrics.mean_step(data.truth, scale=cm) if data.truth.shape[1] >= 2 else float("nan")
    ref_ok = bool(np.isfinite(ref) and ref > 0)
    common = dict(bones=counted, normalize="paper", truth=data.truth, fps=data.fps, horizons_ms=horizons,
                  reference_speed=ref if ref_ok else None, block=int(retention_block))
    found_feet = resolve_feet(feet, data)
    if found_feet is not None:
        common.update(feet=found_feet, up=up)
    scorer = None
    if classifier is not None:   # before any generation: its errors come first
        from motionzoo.evaluation.recognition import RecognitionScorer

        scorer = RecognitionScorer(classifier, test_data, int(data.seed.shape[0]),
                                   int(data.truth.shape[1]))
        if len(next(iter(scorer.requested.values()))) != data.seed.shape[0]:
            raise ValueError("evaluate_models: the seeds and their labels disagree in number")
    names = [str(n) for n in models] + [GROUND_TRUTH]
    diverged: dict[str, int] = {}
    recognized: dict[str, dict] = {}
    scores, sampled = {}, []
    for name, entry in models.items():
        # (model, normalizer[, representation]): a model trained with its own normaliser and
        # frame representation (e.g. one per run); else the test data's.
        model, model_normalizer, representation = _unpack_entry(
            entry, data.normalizer, getattr(test_data, "representation_", None), normalizer)
        _check_skeleton(str(name), model, data.joint_names)
        with warnings.catch_warnings():   # a tuple's deprecation was said once, above
            if isinstance(entry, tuple):
                warnings.simplefilter("ignore", DeprecationWarning)
            try:
                draws = bool(sample) and getattr(model, "output_distribution", None) is not None
                if draws:
                    sampled.append(str(name))
                frames = generate(model, data.seed, n_frames, mode=mode, batch_size=batch_size,
                                  normalizer=model_normalizer, verbose=verbose,
                                  representation=representation, parents=data.parents,
                                  labels=data.labels_for(model), sample=draws,
                                  temperature=temperature if draws else None,
                                  random_state=random_state)
            except GenerationDiverged as error:   # scored as NaN, marked as diverged
                frames = np.asarray(error.frames, dtype=np.float64)
                diverged[str(name)] = int(error.frame)
        scores[str(name)] = score_motion(frames, data.seed, data.parents, cm, **common)
        if scorer is not None:
            recognized[str(name)] = scorer.score(frames)
    scores[GROUND_TRUTH] = score_motion(data.truth, data.seed, data.parents, cm, **common)
    if scorer is not None:
        recognized[GROUND_TRUTH] = scorer.score(data.truth)
    return EvaluationReport(
        names=names,
        table={n: {**table_row(scores[n], energy_threshold, horizons), **recognized.get(n, {})}
               for n in names},
        ijv_per_frame={n: scores[n]["ijv_per_frame"] for n in names},
        ijv_per_joint={n: scores[n]["ijv_per_joint"] for n in names},
        ijv_per_sample={n: scores[n]["ijv_per_sample"] for n in names},
        energy={n: scores[n]["energy"] for n in names},
        mid={n: scores[n]["mid"] for n in names},
        joints=counted,
        joint_names=None if data.joint_names is None else [data.joint_names[j] for j in counted],
        retention_per_block={n: scores[n].get("retention", np.zeros(0)) for n in names},
        position_error={n: scores[n]["position_error"] for n in names},
        settings={"n_frames": int(n_frames), "truth_frames": int(data.truth.shape[1]),
                  "n_seeds": int(data.seed.shape[0]), "mode": mode,
                  "cm_per_unit": cm, "cm_known": bool(known_cm),
                  "fps": data.fps, "fps_known": data.fps_known, "horizons_ms": horizons,
                  "retention_block": int(retention_block), "reference_step": ref if ref_ok else None,
                  "bones": bones_how,
                  "rigid_links": link_names(counted, data.joint_names),
                  "non_rigid_links": link_names(left_out, data.joint_names),
                  "energy_threshold": energy_threshold,
                  "feet": None if found_feet is None else list(found_feet.names), "up": up,
                  # model -> first generated frame that was NaN or infinite (its figures are NaN)
                  "diverged": diverged,
                  # the models that drew their frames (sample=True), and at what temperature
                  "sampled": sampled, "temperature": temperature if sampled else None,
                  # the classifier's columns: counts, caps, what was requested (None: none)
                  "recognition": None if scorer is None else scorer.settings()},
    )
