"""Recurrent layers of the zoo (interface stub: Keras' own layers plus a single-step API).

The fast-path issue (#5) replaces the internals with a torch autograd kernel;
the interface below is the contract the models and generation code rely on:

- weights ``kernel (F, 4U)``, ``recurrent_kernel (U, 4U)``, ``bias (4U,)`` in Keras'
  gate order, so ``set_weights(keras_lstm.get_weights())`` works;
- ``get_initial_state(batch_size) -> list`` of state tensors;
- ``step(x_t, states) -> (h_t, new_states)`` for one frame ``x_t`` of shape (B, F).
"""
from __future__ import annotations

import keras

from motionzoo.models.activations import get_activation


@keras.saving.register_keras_serializable(package="motionzoo")
class MotionLSTM(keras.layers.LSTM):
    """LSTM with the paper's defaults and a cheap single-step API for generation."""

    def __init__(self, units, recurrent_activation="hard_sigmoid_keras2", **kwargs):
        self._recurrent_activation_name = recurrent_activation
        super().__init__(units, recurrent_activation=get_activation(recurrent_activation), **kwargs)

    def get_initial_state(self, batch_size):
        return self.cell.get_initial_state(batch_size)

    def step(self, x_t, states):
        h, new_states = self.cell(x_t, states)
        return h, list(new_states)


@keras.saving.register_keras_serializable(package="motionzoo")
class MotionGRU(keras.layers.GRU):
    """GRU with a cheap single-step API for generation."""

    def __init__(self, units, recurrent_activation="hard_sigmoid_keras2", **kwargs):
        super().__init__(units, recurrent_activation=get_activation(recurrent_activation), **kwargs)

    def get_initial_state(self, batch_size):
        return self.cell.get_initial_state(batch_size)

    def step(self, x_t, states):
        h, new_states = self.cell(x_t, states)
        new_states = new_states if isinstance(new_states, (list, tuple)) else [new_states]
        return h, list(new_states)
