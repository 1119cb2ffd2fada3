"""What keeping freed buffers for reuse (``motionzoo._backend.tune_cpu_memory``) does to a training step.

A training step allocates and frees the same buffers of several MiB every step. With glibc's
defaults they go back to the OS when freed and are page-faulted in again by the next step.
Importing motionzoo sets glibc's ``M_MMAP_THRESHOLD`` / ``M_TRIM_THRESHOLD`` so they are kept.
The setting is process-wide and what a heap keeps depends on all that ran before, so the two
cannot be compared in one process: each workload runs in fresh child processes, alternately
with ``MOTIONZOO_CPU_MEMORY=0`` (the C library's defaults) and ``=1``, and the ratio is of the
medians over the rounds. ``--huge-pages`` adds a third setting: the thresholds and torch's
``THP_MEM_ALLOC_ENABLE=1`` (transparent huge pages for its allocations of 2 MiB and more), which
motionzoo does not set (measured: faster for ``torch.nn.LSTM``, slower for the zoo kernel).

Workloads: the bar's size (2 x 512 units, T = 200, B = 32) for the zoo stack and
``torch.nn.LSTM`` (as ``benchmarks/recurrent.py`` builds them), and ``lstm3_long_small``
(64 x 60 frames, 3 x 256) teacher-forced and with its recipe's auto-conditioning 5/10.

Usage:
    python benchmarks/memory_reuse.py [--rounds 5] [--steps 5] [--workloads zoo torch tf ac] [--huge-pages]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import time

WORKLOADS = {
    "zoo": "zoo MotionLSTM stack, 2 x 512, T 200, B 32",
    "torch": "torch.nn.LSTM, 2 x 512, T 200, B 32",
    "tf": "lstm3_long_small, teacher forcing",
    "ac": "lstm3_long_small, auto-conditioning 5/10 (the recipe's)",
}


def _step(workload: str):
    import numpy as np

    import motionzoo

    if workload in ("zoo", "torch"):
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import recurrent

        return recurrent.make_variant("z" if workload == "zoo" else "b", 2, 512, 200, 32, 192)
    import keras

    rng = np.random.default_rng(0)
    x = rng.normal(size=(64, 60, 66)).astype("float32")
    y = rng.normal(size=x.shape).astype("float32")
    keras.utils.set_random_seed(0)
    over = {"scheme": "teacher_forcing"} if workload == "tf" else {}   # the entry's own: AC 5/10
    model = motionzoo.build("lstm3_long_small", input_dim=66, units=256, window=60, bone_loss=0.0, **over)
    return lambda: model.train_on_batch(x, y)


def child(workload: str, steps: int) -> dict:
    """Run in a fresh process: seconds, system seconds and page faults per step."""
    import resource

    import motionzoo  # sets the thresholds (or not, by MOTIONZOO_CPU_MEMORY)

    step = _step(workload)
    for _ in range(2):
        step()   # warm-up: optimizer state, GEMM choices, the fused op
    before, start = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(steps):
        step()
    after = resource.getrusage(resource.RUSAGE_SELF)
    return {"s": (time.perf_counter() - start) / steps, "sys": (after.ru_stime - before.ru_stime) / steps,
            "faults": (after.ru_minflt - before.ru_minflt) / steps,
            "kept": motionzoo._backend.CPU_MEMORY["mallopt"]}


SETTINGS = {"default": {"MOTIONZOO_CPU_MEMORY": "0"}, "kept": {"MOTIONZOO_CPU_MEMORY": "1"},
            "kept + huge pages": {"MOTIONZOO_CPU_MEMORY": "1", "THP_MEM_ALLOC_ENABLE": "1"}}


def _run_child(workload: str, steps: int, setting: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "THP_MEM_ALLOC_ENABLE"}
    env.update(SETTINGS[setting])
    out = subprocess.run([sys.executable, __file__, "--_child", workload, "--steps", str(steps)],
                         env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=5, help="timed training steps per child")
    ap.add_argument("--workloads", nargs="+", default=list(WORKLOADS), choices=list(WORKLOADS))
    ap.add_argument("--huge-pages", action="store_true", help="also time the thresholds with huge pages")
    ap.add_argument("--_child", dest="child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.steps)))
        return
    from motionzoo.models.layers import _gemm

    settings = list(SETTINGS) if args.huge_pages else ["default", "kept"]
    key = _gemm.machine_key()
    print(f"CPU: {key['cpu']}; ISA: {' '.join(key['isa'])}; torch {key['torch']}; "
          f"median of {args.rounds} rounds, {args.steps} steps per child process, the settings' "
          f"order shuffled every round")
    print("| workload | setting | s / step | speed-up over default | page faults / step | system s / step |")
    print("|---|---|---:|---:|---:|---:|")
    order = random.Random(0)
    for workload in args.workloads:
        runs = {k: [] for k in settings}
        for _ in range(args.rounds):
            for setting in order.sample(settings, len(settings)):
                runs[setting].append(_run_child(workload, args.steps, setting))
        med = {k: {f: statistics.median(run[f] for run in v) for f in ("s", "sys", "faults")}
               for k, v in runs.items()}
        for setting in settings:
            m = med[setting]
            print(f"| {WORKLOADS[workload]} | {setting} | {m['s']:.3f} | {med['default']['s'] / m['s']:.2f}x "
                  f"| {m['faults']:.0f} | {m['sys']:.3f} |", flush=True)
        if not runs["kept"][0]["kept"]:
            print("  (the thresholds could not be set here: not Linux with glibc?)")


if __name__ == "__main__":
    main()
