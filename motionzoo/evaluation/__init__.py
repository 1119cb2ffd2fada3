"""Table-1 evaluation (Khan et al. 2017) plus drift and freezing figures, for several models and ground truth.

:func:`evaluate_models` draws the same seed windows for every model, generates
``n_frames`` frames from each with :func:`motionzoo.synthesis.generate`, and scores
them next to the ground truth, i.e. the real continuation of the same seeds
(``truth_frames`` frames of it, default ``n_frames``).

IJV counts rigid links only. Which links are bones is decided once, from the real frames
(seeds and their true continuations, :func:`motionzoo.metrics.rigid_links`), recorded in
``settings["rigid_links"]`` / ``settings["non_rigid_links"]`` and used for every row: on
Bandai-Namco files the link Hips -> joint_Root carries the world translation and is left
out; on CMU-like files every link is kept.

Table columns (one row per model, then ``"ground truth"``):

- ``IJV_avg`` (cm): Table 1's figure, the paper's Eq. 2 over the rigid links divided by
  K = J, the total number of joints (``normalize="paper"``), reference the seed's first
  frame, averaged over samples and generated frames;
- ``IJV_bones`` (cm): the same errors as a mean per counted bone (``normalize="bones"``);
- ``foot_skate`` (cm per contact frame), ``contact_share``, ``penetration`` (cm) and
  ``below_ground`` (share of frames), where the rig's foot joints are found by name or given
  (``feet=``; :mod:`motionzoo.feet`): contacts, the ground and the thresholds come from each
  seed (real frames) and apply to that sample's generated frames and to its true continuation.
  Foot skate is the horizontal travel of foot joints in contact, summed over every sample and
  divided by the contact steps; ``contact_share`` is the share of (frame, foot joint) pairs in
  contact; penetration is the lowest foot joint's depth below the ground, mean over frames;
- ``MID_avg`` (cm): MID per sample, averaged over samples;
- ``Energy_avg`` / ``Energy_std``: energy per sample, then mean and (population)
  standard deviation over samples;
- ``err_80ms`` ... ``err_1000ms`` (cm): mean joint position error against the true
  continuation at each horizon (:func:`motionzoo.metrics.position_error`); NaN where the
  truth (or the generation) is shorter; 0 for the ground truth where it exists;
- ``retention_worst``: the block of generated frames whose per-step motion is furthest from
  the real continuations' (:func:`motionzoo.metrics.retention`, reference
  :func:`~motionzoo.metrics.mean_step` of the ground-truth continuations): ~1 moves like
  the data, ~0 has frozen, >> 1 explodes. NaN when no block is long enough.

Units: positions are multiplied by ``cm_per_unit`` before scoring, so IJV, MID and errors
are in cm and energy in cm^2 (the paper prints energy without a unit). When the scale is
unknown (``cm_per_unit`` None here and on the dataset) everything is in the data's own units
and the table says ``units``.

Example:
    >>> import motionzoo
    >>> report = motionzoo.evaluate_models({"LSTM3": m3}, test_ds, n_frames=400)   # doctest: +SKIP
    >>> print(report.to_markdown())                                               # doctest: +SKIP
    >>> report.save("results/table1")                                             # doctest: +SKIP

The package, one concept per module:

- :mod:`~motionzoo.evaluation.seeds`: what is scored: seeds, true continuations, skeleton,
  rigid links and feet (:func:`resolve_data`, :func:`resolve_bones`);
- :mod:`~motionzoo.evaluation.scoring`: :func:`score_motion`, one model's figures;
- :mod:`~motionzoo.evaluation.columns`: the table's columns and one row from the scores;
- :mod:`~motionzoo.evaluation.report`: :class:`EvaluationReport`;
- :mod:`~motionzoo.evaluation.writers`: Markdown, CSV, JSON and arrays, written atomically, and
  reading a saved report back;
- :mod:`~motionzoo.evaluation.evaluate`: :func:`evaluate_models`, which runs them in turn.
"""
from __future__ import annotations

# also reachable here, as before the package: the constants, and the seed resolution that
# motionzoo.callbacks.MotionQuality shares with evaluate_models
from motionzoo.evaluation.columns import COLUMNS, GROUND_TRUTH, error_column  # noqa: F401
from motionzoo.evaluation.evaluate import evaluate_models
from motionzoo.evaluation.report import EvaluationReport
from motionzoo.evaluation.scoring import HORIZONS_MS, RETENTION_BLOCK, score_motion  # noqa: F401
from motionzoo.evaluation.seeds import DEFAULT_FPS, EvaluationData, resolve_bones, resolve_data  # noqa: F401

__all__ = ["evaluate_models", "EvaluationReport", "score_motion", "GROUND_TRUTH", "error_column"]
