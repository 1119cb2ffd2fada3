"""Custom Keras layers of the zoo."""
from motionzoo.models.layers.kinematics import ForwardKinematics, rotation_6d_to_matrix
from motionzoo.models.layers.recurrent import MotionGRU, MotionLSTM

__all__ = ["ForwardKinematics", "MotionLSTM", "MotionGRU", "rotation_6d_to_matrix"]
