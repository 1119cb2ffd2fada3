"""Importing motionzoo keeps freed buffers for reuse (motionzoo._backend.tune_cpu_memory): a
repeated pattern of allocations, as a training step's, stops page-faulting after its first run."""
from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

glibc_linux = pytest.mark.skipif(not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
                                 reason="the thresholds are glibc's")

# four 8 MiB buffers made, touched and freed together, as a step's gates and gradients are: with
# glibc's defaults the heap they leave is over its trim threshold (twice the largest block
# freed), so part of it goes back to the OS and the next round faults it in again
_STEPS = """
import json, resource, sys
import motionzoo, numpy as np
faults = []
for _ in range(5):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    buffers = [np.ones(2 << 20, dtype=np.float32) for _ in range(4)]
    del buffers
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(json.dumps({"set": motionzoo._backend.CPU_MEMORY["mallopt"], "faults": faults}))
"""


def _rounds(setting: str) -> dict:
    env = {**os.environ, "MOTIONZOO_CPU_MEMORY": setting}
    out = subprocess.run([sys.executable, "-c", _STEPS], env=env, capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@glibc_linux
def test_freed_buffers_are_reused_instead_of_faulted_in_again():
    kept, default = _rounds("1"), _rounds("0")
    pages = 4 * (8 << 20) // os.sysconf("SC_PAGE_SIZE")
    assert kept["set"] is True and default["set"] is False
    assert kept["faults"][0] > pages // 8                  # the first round faults the heap in
    assert max(kept["faults"][1:]) < pages // 100           # later rounds reuse it
    assert min(default["faults"][1:]) > pages // 8          # glibc's defaults: every round again (a
    #                                                         buffer's worth here: 2,028 of 8,192)


def test_the_switch_refuses_other_values():
    env = {**os.environ, "MOTIONZOO_CPU_MEMORY": "yes"}
    run = subprocess.run([sys.executable, "-c", "import motionzoo"], env=env, capture_output=True, text=True)
    assert run.returncode != 0
    assert "MOTIONZOO_CPU_MEMORY must be 0 (the C library's defaults) or 1; found 'yes'" in run.stderr
