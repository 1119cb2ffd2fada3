"""Training schemes against error accumulation: what a model is fed while it learns.

A model trained only on real input frames (teacher forcing, the paper's scheme) never sees
its own mistakes, so at generation time small errors compound: the motion freezes or drifts.
A zoo entry's ``training:`` section picks one of:

- ``teacher_forcing``: real frames only (the paper; the fast recurrent kernel runs whole
  windows).
- ``auto_conditioning``: acLSTM (Zhou et al. 2018): blocks of ``ground_truth_frames`` real
  input frames alternate with blocks of ``condition_frames`` frames in which the model's own
  previous prediction is fed back (acLSTM: 5 and 5). Gradients flow through the fed-back
  predictions. Needs a target at every step (``output_mode: sequence``).
- ``scheduled_sampling``: each input frame after the first is the real one with probability
  ``teacher_forcing_ratio``, else the model's own prediction, per sequence; the ratio
  decays linearly from ``teacher_forcing_start`` to ``teacher_forcing_end`` over
  ``decay_epochs`` epochs (fairmotion's motion-prediction training decays 1 -> 0 over the
  first half of the epochs; Bengio et al. 2015).

and, with any of them, ``input_noise``: Gaussian noise of this standard deviation (in
normalised units) added to the input frames, raised linearly from 0 over
``noise_ramp_epochs`` epochs (the curriculum of Fragkiadaki et al. 2015, ERD); and
``bone_loss``: the weight of a bone-length term added to the training loss
(:class:`motionzoo.bones.BoneLengthLoss`: predicted link lengths against the target's, in
de-normalised positions; 0, the default, leaves the loss as the MSE). ``loss: {mse: 1.0,
bone_length: w}`` in a zoo entry sets the same weight (``motionzoo.models.losses``).

The feedback schemes step the recurrent layers one frame at a time (the input of a step
depends on the previous output), so they cost more per training step than teacher forcing;
``benchmarks/training_schemes.py`` prints the ratio. The epoch a schedule reads is set by the
:class:`motionzoo.callbacks.TrainingSchedule` callback (``train_run`` adds it).

Example:
    >>> s = TrainingScheme.from_config({"scheme": "scheduled_sampling", "decay_epochs": 4})
    >>> [s.teacher_forcing_ratio(e) for e in range(6)]
    [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Mapping

SCHEMES = ("teacher_forcing", "auto_conditioning", "scheduled_sampling")


@dataclass
class TrainingScheme:
    """What the model is fed during training (a zoo entry's ``training:`` section).

    Args:
        scheme: ``"teacher_forcing"``, ``"auto_conditioning"`` or ``"scheduled_sampling"``.
        ground_truth_frames, condition_frames: auto-conditioning's block lengths.
        teacher_forcing_start, teacher_forcing_end, decay_epochs: scheduled sampling's ratio.
        input_noise: std of Gaussian input noise (normalised units) once ramped up.
        noise_ramp_epochs: epochs over which the noise rises from 0 (0: from the start).
        monitor: the logged figure (lower is better) that picks a run's best epoch for
            ``motionzoo train`` (EarlyStopping, ``model.keras``): ``val_loss`` (the paper's), or a
            :class:`~motionzoo.callbacks.MotionQuality` figure such as ``val_retention_gap``
            (how far generated motion is from the data's) for models judged by free-running
            generation rather than one-step error.
        bone_loss: weight of the bone-length term added to the training loss (0: off, the
            default). Needs the model's conventions (``fit`` on a ``MotionSequence`` attaches
            them); validation loss stays the plain MSE.
    """

    scheme: str = "teacher_forcing"
    ground_truth_frames: int = 5
    condition_frames: int = 5
    teacher_forcing_start: float = 1.0
    teacher_forcing_end: float = 0.0
    decay_epochs: int = 10
    input_noise: float = 0.0
    noise_ramp_epochs: int = 0
    monitor: str = "val_loss"
    bone_loss: float = 0.0

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"training.scheme must be one of {SCHEMES}; got {self.scheme!r}")
        for name in ("ground_truth_frames", "condition_frames", "decay_epochs", "noise_ramp_epochs"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 0:
                raise ValueError(f"training.{name} must be an integer >= 0; got {value!r}")
            setattr(self, name, int(value))
        if self.scheme == "auto_conditioning" and self.ground_truth_frames < 1:
            raise ValueError("training.ground_truth_frames must be >= 1 for auto_conditioning")
        for name in ("teacher_forcing_start", "teacher_forcing_end"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"training.{name} must be in [0, 1]; got {value!r}")
            setattr(self, name, value)
        if not isinstance(self.monitor, str) or not self.monitor:
            raise ValueError(f"training.monitor must be a logged figure's name; got {self.monitor!r}")
        self.input_noise = float(self.input_noise)
        if not self.input_noise >= 0.0:
            raise ValueError(f"training.input_noise must be >= 0; got {self.input_noise!r}")
        if isinstance(self.bone_loss, bool) or not isinstance(self.bone_loss, (int, float)):
            raise ValueError(f"training.bone_loss must be a number >= 0; got {self.bone_loss!r}")
        self.bone_loss = float(self.bone_loss)
        if not self.bone_loss >= 0.0:
            raise ValueError(f"training.bone_loss must be a number >= 0; got {self.bone_loss!r}")

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None) -> "TrainingScheme":
        """From a ``training:`` section (None: teacher forcing); unknown keys raise."""
        config = dict(config or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(config) - known)
        if unknown:
            raise ValueError(f"training: unknown field(s) {unknown}; valid fields are {sorted(known)}")
        return cls(**config)

    def get_config(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def feeds_back(self) -> bool:
        """Whether the model's own predictions are fed back during training."""
        return self.scheme != "teacher_forcing"

    def teacher_forcing_ratio(self, epoch: int) -> float:
        """Share of real input frames at ``epoch``: 1 for teacher forcing, the decayed ratio
        for scheduled sampling, ground_truth / (ground_truth + condition) for auto-conditioning."""
        if self.scheme == "teacher_forcing":
            return 1.0
        if self.scheme == "auto_conditioning":
            return self.ground_truth_frames / (self.ground_truth_frames + self.condition_frames)
        if self.decay_epochs == 0:
            return self.teacher_forcing_end
        t = min(max(epoch, 0) / self.decay_epochs, 1.0)
        return self.teacher_forcing_start + t * (self.teacher_forcing_end - self.teacher_forcing_start)

    def noise_std(self, epoch: int) -> float:
        """Input-noise standard deviation at ``epoch``."""
        if self.noise_ramp_epochs == 0:
            return self.input_noise
        return self.input_noise * min(max(epoch, 0) / self.noise_ramp_epochs, 1.0)

    def uses_real_frame(self, t: int) -> bool:
        """Auto-conditioning: whether input step ``t`` is a real frame (step 0 always is)."""
        period = self.ground_truth_frames + self.condition_frames
        return t == 0 or t % period < self.ground_truth_frames
