"""Custom Keras layers of the zoo."""
from motionzoo.models.layers.recurrent import MotionGRU, MotionLSTM

__all__ = ["MotionLSTM", "MotionGRU"]
