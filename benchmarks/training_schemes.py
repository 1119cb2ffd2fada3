"""What each training scheme costs per training step, against plain teacher forcing.

One ``train_on_batch`` of a sequence-target LSTM3 (``lstm3_long_small``'s size by default:
3 x 256 units, 60-frame windows, batch 64, 66 features = Bandai-Namco's 22 joints in the local
representation) under each scheme of :mod:`motionzoo.models.schemes`. Rounds are interleaved
and medians reported, with the ratio to teacher forcing measured in the same run.

Teacher forcing and input noise run whole windows through the fast recurrent kernel; the
feedback schemes (auto-conditioning, scheduled sampling below ratio 1) step the layers one
frame at a time, because each input depends on the previous output: the whole unroll (every
frame, every layer and a linear head) is one autograd node, the weight gradients formed once per
unroll (``_feedback.FeedbackStack.sequence`` over ``_feedback.FeedbackLSTM`` layers). The rows
"one node per frame" and "one node per layer and frame" are the same step as it ran before
(a node per frame for the stack, the head through autograd; then a node per layer too); the
Gaussian-head rows are ``lstm3_long_small_gauss``'s head, the conditioned rows
``lstm3_long_small_cond`` (a label per frame beside every frame, the Gaussian head; its share is
of its own bound, whose first layer is wider by the labels' embeddings). The
row "per-op step" is the same auto-conditioning through ``MotionLSTM.step``'s autograd ops, the
path before the fused step. Each frame's pointwise work (gates, cell, and the backward's
products) is one compiled op where it can be built (``_fused``); the rows "unfused pointwise
ops" are the same steps with that work as separate torch ops, timed in the same rounds.

The GEMM bound: the step's matmul FLOPs (forward, and twice that backward) at the rate of this
machine's fastest per-frame GEMM (``_gemm.StepGemm``) at the layers' shapes
(batch x (inputs + units) x 4 units), timed in every round (the machine's speed drifts); printed
with the ISA and the 2048^3 peak. The ratio to teacher forcing and the share of the bound are
medians of each round's own.

Run:
    python benchmarks/training_schemes.py [--units 256] [--window 60] [--batch 64] [--rounds 5]
"""
from __future__ import annotations

import argparse
import contextlib
import statistics
import time

import numpy as np

import motionzoo  # noqa: F401  (torch backend, flush denormals)

# isort: split
import keras

SCHEMES = {
    "teacher forcing": {},
    "input noise 0.1": {"input_noise": 0.1},
    "scheduled sampling (ratio 0.5)": {"scheme": "scheduled_sampling", "teacher_forcing_start": 0.5,
                                       "teacher_forcing_end": 0.5},
    "auto-conditioning 5/5": {"scheme": "auto_conditioning", "ground_truth_frames": 5,
                              "condition_frames": 5},
    "auto-conditioning 5/10 (the recipe's)": {"scheme": "auto_conditioning", "ground_truth_frames": 5,
                                              "condition_frames": 10},
    "auto-conditioning 5/10, per-op step": {"scheme": "auto_conditioning", "ground_truth_frames": 5,
                                            "condition_frames": 10},
}
PER_OP = "auto-conditioning 5/10, per-op step"
#: the same steps with the cell's pointwise work as separate torch ops (before the fused op)
UNFUSED = {"teacher forcing, unfused pointwise ops": "teacher forcing",
           "auto-conditioning 5/10, unfused pointwise ops": "auto-conditioning 5/10 (the recipe's)"}
SCHEMES.update({name: SCHEMES[like] for name, like in UNFUSED.items()})
#: the same step with one autograd node per frame (before the whole unroll's one node), and
#: with one per layer and frame (before the stacked node)
PER_FRAME = "auto-conditioning 5/10, one node per frame"
PER_LAYER = "auto-conditioning 5/10, one node per layer and frame"
SCHEMES[PER_FRAME] = SCHEMES[PER_LAYER] = SCHEMES["auto-conditioning 5/10 (the recipe's)"]
#: lstm3_long_small_gauss's head (a Gaussian, its NLL), whole unroll and frame by frame
GAUSS = "auto-conditioning 5/10, Gaussian head (lstm3_long_small_gauss)"
GAUSS_PER_FRAME = "auto-conditioning 5/10, Gaussian head, one node per frame"
SCHEMES[GAUSS] = SCHEMES[GAUSS_PER_FRAME] = {**SCHEMES["auto-conditioning 5/10 (the recipe's)"],
                                             "output_head": "gaussian"}
#: lstm3_long_small_cond (labels per frame beside every frame, the Gaussian head): its own entry
COND = "lstm3_long_small_cond (labels, Gaussian head)"
COND_PER_FRAME = "lstm3_long_small_cond, one node per frame"
SCHEMES[COND] = SCHEMES[COND_PER_FRAME] = {**SCHEMES["auto-conditioning 5/10 (the recipe's)"],
                                           "entry": "lstm3_long_small_cond"}


class _PerLayerStack:
    """``FeedbackStack``'s interface over the layers' own steps: one autograd node each."""

    def __init__(self, layers):
        self.layers, self.weights = list(layers), layers[0].weights

    def step(self, x, states):
        new, h = [], x
        for k, layer in enumerate(self.layers):
            h, c = layer.step(h, states[2 * k], states[2 * k + 1])
            new += [h, c]
        return h, new


@contextlib.contextmanager
def _variant(name: str):
    """Within: the row's variant of the step (unfused pointwise ops, or a node per layer)."""
    from motionzoo.models import base
    from motionzoo.models.layers import _feedback

    stack, whole = _feedback.FeedbackStack, base.MotionModel._whole_unroll_head
    if name in (PER_FRAME, PER_LAYER, GAUSS_PER_FRAME, COND_PER_FRAME):
        base.MotionModel._whole_unroll_head = lambda *args: None
    if name == PER_LAYER:
        _feedback.FeedbackStack = _PerLayerStack
    try:
        with _unfused(name in UNFUSED):
            yield
    finally:
        _feedback.FeedbackStack, base.MotionModel._whole_unroll_head = stack, whole


@contextlib.contextmanager
def _unfused(on: bool):
    """Within: the layers skip the fused pointwise op (``_fused.usable`` answers None)."""
    from motionzoo.models.layers import _fused

    usable = _fused.usable
    if on:
        _fused.usable = lambda *tensors: None
    try:
        yield
    finally:
        _fused.usable = usable


def _gemm_rate(m: int, k: int, n: int, reps: int = 200) -> float:
    """GFLOP/s of this machine's per-frame GEMM path for (m, k) @ (k, n): best of 5 warm runs."""
    import torch

    from motionzoo.models.layers import _gemm

    gemm = _gemm.StepGemm(torch.randn(k, n), m)
    x = torch.randn(m, k)
    for _ in range(10):
        gemm(x)
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(reps):
            gemm(x)
        best = min(best, (time.perf_counter() - t) / reps)
    return 2 * m * k * n / best / 1e9


def _products(batch: int, window: int, widths: list[int], units: int, features: int,
              feedback: bool) -> list:
    """The products of one training step, as calls on the paths the layers take.

    Teacher forcing (``feedback=False``, the sequence kernel), per layer: the input projection
    over all frames, one recurrent product a frame forward and one backward (batch x units x
    4 units: narrower than the bound's batch x (inputs + units)), the input gradient (above the
    first layer) and both weight gradients over all frames. The feedback unroll
    (``feedback=True``): per layer and frame ``[x, h] @ [W; U]`` and its backward
    ``dz @ [W; U]^T`` (the bound's own shapes), one weight gradient over all frames; the head
    once a frame too. Then the linear head's three products (over all frames, or its weight's).
    """
    import torch

    from motionzoo.models.layers import _gemm

    g = torch.Generator().manual_seed(0)
    M, U, B, T = batch * window, units, batch, window

    def rnd(*shape):
        return torch.randn(*shape, generator=g)

    def frames(gemm, x):
        return lambda: [gemm(x) for _ in range(T)]

    work = []
    for k, F in enumerate(widths):
        dz = rnd(M, 4 * U)
        if feedback:
            w = rnd(F + U, 4 * U)
            work += [frames(_gemm.StepGemm(w, B), rnd(B, F + U)),
                     frames(_gemm.StepGemm(w.t(), B), rnd(B, 4 * U)),
                     lambda x=rnd(M, F + U), dz=dz: _gemm.weight_gradient(x, dz, bias=True)]
            continue
        x, w, hs, h, d = rnd(M, F), rnd(F, 4 * U), rnd(M, U), rnd(B, U), rnd(B, 4 * U)
        work += [lambda x=x, w=w, b=rnd(4 * U): _gemm.matmul(x, w, b),
                 frames(_gemm.StepGemm(rnd(U, 4 * U), B, op="add"), h),
                 frames(_gemm.StepGemm(rnd(4 * U, U), B), d),
                 lambda x=x, dz=dz: _gemm.weight_gradient(x, dz, bias=True),
                 # the recurrent weight's: the initial state's rows, the other frames' added in place
                 lambda h=h, d=d, hs=hs, dz=dz: _gemm.addmm_(_gemm.matmul(h.t(), d), hs[B:].t(), dz[B:])]
        if k:
            work.append(lambda dz=dz, w=w: _gemm.matmul(dz, w.t()))
    hs, w, dy = rnd(M, U), rnd(U, features), rnd(M, features)
    if feedback:   # a frame at a time, on torch's own matmul as the unroll runs it
        h, d = rnd(B, U), rnd(B, features)
        work += [lambda: [h @ w for _ in range(T)], lambda: [d @ w.t() for _ in range(T)]]
    else:
        work += [lambda: _gemm.matmul(hs, w), lambda: _gemm.matmul(dy, w.t())]
    work.append(lambda: _gemm.matmul(hs.t(), dy))
    return work


def _products_time(work: list, reps: int = 3) -> float:
    """Seconds of one pass over :func:`_products`' calls, best of ``reps``."""
    import torch

    with torch.no_grad():
        for fn in work:
            fn()
        return min(sum(_timed(fn) for fn in work) for _ in range(reps))


def _peak() -> float:
    """GFLOP/s of a 2048^3 float32 product on the best path here (``mm`` or oneDNN)."""
    from motionzoo.models.layers import _gemm

    return max(_gemm.matmul_rates(2048, 2048, 2048, reps=5).values())


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _isa() -> str:
    import torch

    return torch.backends.cpu.get_cpu_capability()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--units", type=int, default=256)
    ap.add_argument("--window", type=int, default=60)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--features", type=int, default=66)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=3, help="training steps timed per round")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    x = rng.normal(size=(args.batch, args.window, args.features)).astype("float32")
    y = rng.normal(size=x.shape).astype("float32")
    models, inputs = {}, {}
    for name, over in SCHEMES.items():
        keras.utils.set_random_seed(0)
        over = dict(over)
        entry = over.pop("entry", "lstm3_long_small")
        # bone_loss=0: the bone term needs a skeleton (random data have none) and costs the
        # same under every scheme; what differs is how the layers are stepped
        model = motionzoo.build(entry, input_dim=args.features, units=args.units, window=args.window,
                                bone_loss=0.0, **{"scheme": "teacher_forcing", **over})
        models[name], inputs[name] = model, x
        if model.conditioned:   # a label per frame, as the transition augmentation feeds them
            ids = np.asarray(model.conditioning.ids({"content": "walk", "style": "old"}, args.batch))
            inputs[name] = {"frames": x, "labels": np.repeat(ids[:, None], args.window, axis=1)}
        if name == PER_OP:
            for layer in model.recurrent_layers:
                layer.feedback_unroll = lambda *_: None
        with _variant(name):
            model.train_on_batch(inputs[name], y)       # warm-up
    # the GEMM bound of one training step: forward matmuls once, backward twice, at the rate of
    # the per-frame GEMMs timed in every round (this machine's speed drifts from minute to minute)
    U, B, T = args.units, args.batch, args.window
    widths = {name: [int(layer.cell.kernel.shape[0]) for layer in model.recurrent_layers]
              for name, model in models.items()}
    shapes = sorted({F for w in widths.values() for F in w})
    flops = sum(2 * B * T * (F + U) * 4 * U for F in widths["teacher forcing"]) * 3
    times: dict[str, list[float]] = {n: [] for n in SCHEMES}
    bounds: dict[str, list[float]] = {n: [] for n in SCHEMES}
    # the step's products alone, at the shapes the layers run them, each round: where the time
    # goes beyond the bound is what the bound's shapes do not capture, and everything else
    accounted = {"teacher forcing": False, "auto-conditioning 5/10 (the recipe's)": True}
    product_calls = {name: _products(B, T, widths[name], U, args.features, feedback)
                     for name, feedback in accounted.items()}
    products: dict[str, list[float]] = {name: [] for name in accounted}
    all_rates = []
    order = np.random.default_rng(1)
    for _ in range(args.rounds):
        rates = {F: _gemm_rate(B, F + U, 4 * U, reps=50) for F in shapes}
        all_rates.append(rates)
        for name, calls in product_calls.items():
            products[name].append(_products_time(calls))
        for name in models:
            bounds[name].append(sum(2 * B * T * (F + U) * 4 * U * 3 / (rates[F] * 1e9) for F in widths[name]))
        # a new order each round: the first model after another's steps pays for cold caches
        for name in order.permutation(list(models)):
            model = models[name]
            with _variant(name):
                t = time.perf_counter()
                for _ in range(args.steps):
                    model.train_on_batch(inputs[name], y)
                times[name].append((time.perf_counter() - t) / args.steps)
    bound = statistics.median(bounds["teacher forcing"])
    rates = [statistics.median(r[F] for r in all_rates) for F in widths["teacher forcing"]]
    widths = widths["teacher forcing"]
    span = (min(bounds["teacher forcing"]), max(bounds["teacher forcing"]))
    print(f"LSTM3 {U} units, window {T}, batch {B}, {args.features} features; median of "
          f"{args.rounds} rounds x {args.steps} steps; ISA {_isa()}, {torch_threads()} threads, "
          f"float32 peak {_peak():.0f} GFLOP/s (2048^3); per-frame GEMM "
          + ", ".join(f"{B}x{F + U}x{4 * U} {r:.0f}" for F, r in zip(widths, rates))
          + f" GFLOP/s (medians of the rounds); {flops / 1e9:.1f} GFLOP a step, GEMM bound {bound:.3f} s "
          f"({span[0]:.3f}-{span[1]:.3f} over the rounds; the conditioned rows' own, with the labels' "
          f"inputs: {statistics.median(bounds[COND]):.3f} s)")
    from motionzoo.models.layers import _fused

    print("fused pointwise LSTM step: " + ("built for " + _isa() if _fused.lstm_pointwise() is not None
                                          else "not available (the unfused rows are the same steps)"))
    print("| scheme | s / step | x teacher forcing | of the GEMM bound |")
    print("|---|---:|---:|---:|")
    base = times["teacher forcing"]
    for name in SCHEMES:   # ratios and shares: medians of the rounds' own
        ratio = statistics.median(t / b for t, b in zip(times[name], base))
        share = statistics.median(b / t for t, b in zip(times[name], bounds[name]))
        print(f"| {name} | {statistics.median(times[name]):.3f} | {ratio:.2f} | {share:.0%} |")
    for name in accounted:   # where the time goes: the products alone against the bound, and the rest
        p, t, bd = products[name], times[name], bounds[name]
        print(f"{name}: its products alone (at the layers' own shapes) {statistics.median(p):.3f} s = "
              f"{statistics.median(b / q for b, q in zip(bd, p)):.0%} of the bound's rate; everything else "
              f"(cells, copies, Keras and the optimizer, the loss) "
              f"{statistics.median(x - q for x, q in zip(t, p)):.3f} s = "
              f"{statistics.median((x - q) / x for x, q in zip(t, p)):.0%} of the step")


def torch_threads() -> int:
    import torch

    return torch.get_num_threads()

if __name__ == "__main__":
    main()
