"""Stochastic output heads: a per-frame Gaussian and a mixture density network (Graves 2013).

A zoo entry picks its head with ``architecture: {output_head: gaussian}`` or
``{output_head: mdn, mixtures: K}``; left out (or ``deterministic``) the head is today's
``Dense(3J)``. A stochastic head maps the last recurrent output to the *parameters* of a
distribution over the next frame (packed in one tensor, see each class), and offers:

- ``frame(params)``: the frame deterministic consumers get (``predict``, evaluation, the frames
  fed back in training): the mean (Gaussian) or the mean of the most likely component (MDN);
- ``log_likelihood(y, params)``: per frame, in nats (log-variances clamped to
  :data:`LOG_VAR_RANGE`, the mixture through logsumexp);
- ``nll(y, params)``: the training loss, the mean negative log-likelihood per value (the frame's
  NLL divided by its D values, so it is on the scale of a per-value loss);
- ``sample(params, temperature, generator)``: one draw; ``temperature`` scales the standard
  deviation and, for the MDN, sharpens the mixture weights (``softmax(logits / t)``, Graves 2013
  section 4.2), so ``t -> 0`` gives ``frame(params)``.

Example:
    >>> import keras
    >>> head = GaussianHead(6)
    >>> params = head(keras.ops.zeros((2, 8)))          # (2, 12): means, then log-variances
    >>> tuple(head.frame(params).shape)
    (2, 6)
"""
from __future__ import annotations

import math
from typing import Any

import keras
import numpy as np
from keras import ops

__all__ = ["DistributionHead", "GaussianHead", "MixtureDensityHead", "OUTPUT_HEADS", "LOG_VAR_RANGE",
           "make_generator"]

#: The ``architecture.output_head`` values.
OUTPUT_HEADS = ("deterministic", "gaussian", "mdn")
#: Log-variances are clamped to this range (normalised units: std from 0.0025 to 55) so that the
#: likelihood and its gradient stay finite whatever the layer outputs.
LOG_VAR_RANGE = (-12.0, 8.0)
_LOG_2PI = math.log(2.0 * math.pi)


def make_generator(random_state: Any = None):
    """A ``torch.Generator`` from scikit-learn's ``random_state`` conventions.

    Args:
        random_state: None (fresh entropy: not reproducible), an int seed, a
            ``numpy.random.RandomState`` / ``numpy.random.Generator`` (one integer is drawn from
            it to seed the torch generator) or a ``torch.Generator`` (used as it is).

    Raises:
        ValueError: anything else, or a negative int.

    Example:
        >>> g = make_generator(0)
    """
    import torch

    if isinstance(random_state, torch.Generator):
        return random_state
    generator = torch.Generator()
    if random_state is None:
        generator.seed()
        return generator
    if isinstance(random_state, np.random.RandomState):
        seed = int(random_state.randint(0, 2**31 - 1))
    elif isinstance(random_state, np.random.Generator):
        seed = int(random_state.integers(0, 2**63 - 1))
    elif isinstance(random_state, (int, np.integer)) and not isinstance(random_state, bool):
        seed = int(random_state)
        if seed < 0:
            raise ValueError(f"random_state must be an int >= 0, a numpy RandomState / Generator, a "
                             f"torch.Generator or None; found {random_state!r}")
    else:
        raise ValueError(f"random_state must be an int >= 0, a numpy RandomState / Generator, a "
                         f"torch.Generator or None; found {random_state!r} "
                         f"({type(random_state).__name__})")
    generator.manual_seed(seed)
    return generator


def check_temperature(temperature: Any) -> float:
    """``temperature`` as a float, refused unless it is a finite number > 0."""
    if isinstance(temperature, bool) or not isinstance(temperature, (int, float, np.floating, np.integer)) \
            or not (math.isfinite(float(temperature)) and float(temperature) > 0):
        raise ValueError(f"generate: temperature must be a finite number > 0 (1.0: the model's own "
                         f"spread; smaller: closer to the mean); found {temperature!r}")
    return float(temperature)


class DistributionHead(keras.layers.Layer):
    """A linear layer to the packed parameters of a distribution over a D-value frame.

    Args:
        units: D, the values per frame.
        kernel_initializer, bias_initializer: of the linear layer (the entry's
            ``output_kernel_initializer`` / ``output_bias_initializer``).
        **kwargs: ``keras.layers.Layer`` arguments.
    """

    def __init__(self, units: int, kernel_initializer: Any = "glorot_uniform",
                 bias_initializer: Any = "zeros", **kwargs):
        super().__init__(**kwargs)
        self.units = int(units)
        self.kernel_initializer = keras.initializers.get(kernel_initializer)
        self.bias_initializer = keras.initializers.get(bias_initializer)

    @property
    def n_params(self) -> int:
        raise NotImplementedError

    def build(self, input_shape):
        self.kernel = self.add_weight(name="kernel", shape=(int(input_shape[-1]), self.n_params),
                                      initializer=self.kernel_initializer)
        self.bias = self.add_weight(name="bias", shape=(self.n_params,), initializer=self.bias_initializer)

    def call(self, h):
        return ops.add(ops.matmul(h, self.kernel), self.bias)

    def compute_output_shape(self, input_shape):
        return tuple(input_shape[:-1]) + (self.n_params,)

    def nll(self, y, params, sample_weight=None):
        """The mean negative log-likelihood per value of frames ``y`` (..., D): a scalar.

        ``sample_weight`` (B,) weighs each sample as Keras' losses do (sum over the batch of the
        weighted per-sample loss, divided by the batch size).
        """
        per_frame = -self.log_likelihood(y, params) / float(self.units)   # (B,) or (B, T)
        if sample_weight is None:
            return ops.mean(per_frame)
        per_sample = per_frame if len(per_frame.shape) == 1 else ops.mean(per_frame, axis=-1)
        weight = ops.reshape(ops.cast(sample_weight, "float32"), (-1,))
        return ops.sum(per_sample * weight) / float(per_sample.shape[0])

    def get_config(self) -> dict[str, Any]:
        config = super().get_config()
        config.update(units=self.units,
                      kernel_initializer=keras.initializers.serialize(self.kernel_initializer),
                      bias_initializer=keras.initializers.serialize(self.bias_initializer))
        return config

    @classmethod
    def from_config(cls, config):
        return cls(**config)


def _log_var(lv):
    return ops.clip(ops.cast(lv, "float32"), LOG_VAR_RANGE[0], LOG_VAR_RANGE[1])


@keras.saving.register_keras_serializable(package="motionzoo")
class GaussianHead(DistributionHead):
    """A diagonal Gaussian per frame with a learned log-variance per value.

    Packed parameters (..., 2D): the means, then the log-variances. The NLL per frame is
    ``0.5 * sum_d (log 2 pi + lv_d + (y_d - mu_d)^2 / exp(lv_d))``.

    Example:
        >>> head = GaussianHead(3)
        >>> head(keras.ops.zeros((1, 4))).shape[-1]
        6
    """

    @property
    def n_params(self) -> int:
        return 2 * self.units

    def split(self, params):
        """``(mean, log_variance)``, each (..., D), the log-variance clamped."""
        return params[..., : self.units], _log_var(params[..., self.units:])

    def shift(self, params, frame):
        """The parameters with ``frame`` added to the means (a residual model)."""
        return ops.concatenate([params[..., : self.units] + frame, params[..., self.units:]], axis=-1)

    def frame(self, params):
        return params[..., : self.units]

    def log_likelihood(self, y, params):
        mu, lv = self.split(params)
        err = ops.cast(y, "float32") - ops.cast(mu, "float32")
        return -0.5 * ops.sum(_LOG_2PI + lv + ops.square(err) * ops.exp(-lv), axis=-1)

    def sample(self, params, temperature: float = 1.0, generator=None):
        import torch

        mu, lv = self.split(params)
        eps = torch.randn(tuple(mu.shape), generator=generator, dtype=torch.float32).to(mu.device)
        out = ops.cast(mu, "float32") + temperature * ops.exp(0.5 * lv) * eps
        return ops.cast(out, params.dtype)


@keras.saving.register_keras_serializable(package="motionzoo")
class MixtureDensityHead(DistributionHead):
    """A mixture of K diagonal Gaussians per frame (Graves 2013, section 4.1; Bishop 1994).

    Packed parameters (..., K + 2KD): K mixture logits, then K means of D values, then K
    log-variances of D values (component-major). ``log p(y) = logsumexp_k (log pi_k + log N(y;
    mu_k, diag exp lv_k))`` with ``pi = softmax(logits)``.

    Args:
        units: D, the values per frame.
        mixtures: K, the number of components (>= 1).

    Example:
        >>> head = MixtureDensityHead(3, mixtures=2)
        >>> head(keras.ops.zeros((1, 4))).shape[-1]
        14
    """

    def __init__(self, units: int, mixtures: int = 1, **kwargs):
        super().__init__(units, **kwargs)
        if isinstance(mixtures, bool) or int(mixtures) != mixtures or int(mixtures) < 1:
            raise ValueError(f"MixtureDensityHead: mixtures must be a whole number >= 1, found {mixtures!r}")
        self.mixtures = int(mixtures)

    @property
    def n_params(self) -> int:
        return self.mixtures * (1 + 2 * self.units)

    def split(self, params):
        """``(logits (..., K), means (..., K, D), log_variances (..., K, D))``."""
        K, D = self.mixtures, self.units
        lead = tuple(params.shape[:-1])
        logits = params[..., :K]
        mu = ops.reshape(params[..., K: K + K * D], lead + (K, D))
        lv = _log_var(ops.reshape(params[..., K + K * D:], lead + (K, D)))
        return logits, mu, lv

    def shift(self, params, frame):
        K, D = self.mixtures, self.units
        means = params[..., K: K + K * D] + ops.tile(frame, [1] * (len(frame.shape) - 1) + [K])
        return ops.concatenate([params[..., :K], means, params[..., K + K * D:]], axis=-1)

    def frame(self, params):
        logits, mu, _ = self.split(params)
        best = ops.one_hot(ops.argmax(logits, axis=-1), self.mixtures, dtype=mu.dtype)
        return ops.sum(ops.expand_dims(best, -1) * mu, axis=-2)

    def log_likelihood(self, y, params):
        logits, mu, lv = self.split(params)
        err = ops.expand_dims(ops.cast(y, "float32"), -2) - ops.cast(mu, "float32")
        component = -0.5 * ops.sum(_LOG_2PI + lv + ops.square(err) * ops.exp(-lv), axis=-1)
        log_pi = ops.log_softmax(ops.cast(logits, "float32"), axis=-1)
        return ops.logsumexp(log_pi + component, axis=-1)

    def sample(self, params, temperature: float = 1.0, generator=None):
        import torch

        logits, mu, lv = self.split(params)
        probs = torch.softmax(logits.detach().double().cpu() / temperature, dim=-1)
        pick = torch.multinomial(probs.reshape(-1, self.mixtures), 1, generator=generator)
        pick = pick.reshape(tuple(logits.shape[:-1]) + (1, 1)).to(mu.device)
        index = pick.expand(tuple(mu.shape[:-2]) + (1, self.units))
        mean = torch.gather(mu, -2, index).squeeze(-2).float()
        std = torch.gather(torch.exp(0.5 * lv), -2, index).squeeze(-2)
        eps = torch.randn(tuple(mean.shape), generator=generator, dtype=torch.float32).to(mu.device)
        return (mean + temperature * std * eps).to(params.dtype)

    def get_config(self) -> dict[str, Any]:
        config = super().get_config()
        config["mixtures"] = self.mixtures
        return config


class FrameSampler:
    """Draws frames from a stochastic head: what ``generate(..., sample=True)`` feeds back.

    Args:
        head: the model's :class:`DistributionHead`.
        temperature: > 0; scales the standard deviation (and sharpens the MDN's weights).
        random_state: as :func:`make_generator`.

    Example:
        >>> sampler = FrameSampler(GaussianHead(3), temperature=0.5, random_state=0)
    """

    def __init__(self, head: DistributionHead, temperature: float = 1.0, random_state: Any = None):
        self.head, self.temperature = head, check_temperature(temperature)
        self.generator = make_generator(random_state)

    def __call__(self, params):
        return self.head.sample(params, self.temperature, self.generator)
