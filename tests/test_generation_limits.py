"""An output that cannot fit in memory is refused before anything is generated (issue 21 #6)."""
from __future__ import annotations

import pytest

from motionzoo import synthesis
from motionzoo.cli import main


def test_check_output_size_names_need_have_and_the_most_frames(monkeypatch):
    monkeypatch.setattr(synthesis, "available_memory", lambda: 16 * 66 * 1000)
    synthesis.check_output_size(1000, 1, 66)                   # exactly fits
    with pytest.raises(ValueError) as info:
        synthesis.check_output_size(1001, 1, 66)
    assert "1,001 frames of 1 seed(s) x 66 values need about 0.0 GiB" in str(info.value)
    assert "so at most 1,000 frames fit" in str(info.value)


def test_available_memory_is_a_plausible_number():
    assert 2**20 < synthesis.available_memory() < 2**50


def test_the_cli_refuses_a_billion_frames_in_one_line(tmp_path, capsys):
    out = tmp_path / "x.gif"     # drawn from the whole take (a .bvh/.npz is streamed: test_streaming)
    code = main(["generate", "--preset", "lstm3_long_small", "--frames", "1000000000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists()
    assert "1,000,000,000 frames of 1 seed(s) x 66 values need about 983.5 GiB" in err
    assert "MemoryError" not in err and "Traceback" not in err
