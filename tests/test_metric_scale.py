"""``scale`` / ``cm_per_unit`` must be finite and > 0 wherever a figure or a file takes it
(issue 21 #15): NaN, zero and negative scales were accepted and NaN stored in the .npz."""
from __future__ import annotations

import numpy as np
import pytest

from motionzoo import metrics
from motionzoo.export import save_generated
from motionzoo.synthesis import save_npz

FRAMES = np.arange(24, dtype=float).reshape(4, 6)          # 4 frames of 2 joints
POS = FRAMES.reshape(4, 2, 3)
BAD = [float("nan"), -2, 0, float("inf"), "cm", True]


@pytest.mark.parametrize("scale", BAD)
@pytest.mark.parametrize("name, call", [
    ("ijv", lambda s: metrics.ijv(POS, [-1, 0], scale=s)),
    ("energy", lambda s: metrics.energy(FRAMES, scale=s)),
    ("mid", lambda s: metrics.mid(FRAMES, scale=s)),
    ("mean_step", lambda s: metrics.mean_step(FRAMES, s)),
    ("retention", lambda s: metrics.retention(FRAMES, 1.0, block=2, scale=s)),
    ("position_error", lambda s: metrics.position_error(FRAMES[None], FRAMES[None], 30, scale=s)),
])
def test_every_metric_refuses_a_meaningless_scale(name, call, scale):
    with pytest.raises(ValueError, match=rf"^{name}: scale must be a finite number > 0 .*found "):
        call(scale)


def test_a_good_scale_still_multiplies():
    assert metrics.mid(FRAMES, scale=2.5) == pytest.approx(2.5 * metrics.mid(FRAMES))
    assert metrics.energy(FRAMES, scale=2) == pytest.approx(4 * metrics.energy(FRAMES))


@pytest.mark.parametrize("cm", BAD)
def test_files_refuse_a_bad_cm_per_unit_and_write_nothing(tmp_path, cm):
    for suffix, write in ((".npz", lambda p: save_npz(p, FRAMES, fps=30, cm_per_unit=cm)),
                          (".npz", lambda p: save_generated(p, FRAMES, fps=30, cm_per_unit=cm))):
        path = tmp_path / f"out{suffix}"
        with pytest.raises(ValueError, match="cm_per_unit must be a finite number > 0"):
            write(path)
        assert not path.exists()
    saved = save_npz(tmp_path / "ok.npz", FRAMES, fps=30, cm_per_unit=2.0)
    assert float(np.load(saved)["cm_per_unit"]) == 2.0
