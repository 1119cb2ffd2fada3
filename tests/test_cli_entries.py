"""CLI entries: preset directories where presets are taken, labels that never collide, and
``motionzoo.export`` as an attribute (issue 21 #16, #19, #22)."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

import motionzoo
from motionzoo.cli import _Entry, _unique_name, main
from motionzoo.presets import is_preset_dir, preset_card, preset_dir


def test_export_is_an_attribute_after_import_motionzoo():
    code = "import motionzoo; print(motionzoo.export.save_generated.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "save_generated"
    assert "export" in motionzoo.__all__


def test_the_readme_states_the_presets_real_size_and_dtype():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    card = preset_card("lstm3_long_small")
    size = (preset_dir("lstm3_long_small") / "weights.npz").stat().st_size
    assert card["weights"]["dtype"] == "float16"
    assert f"({size / 1e6:.1f} MB of float16 weights)" in readme
    assert "(5.2 MB)" not in readme


@pytest.fixture
def copied_preset(tmp_path):
    directory = tmp_path / "my_preset"
    shutil.copytree(preset_dir("lstm3_long_small"), directory)
    return directory


def test_generate_takes_a_preset_directory_and_its_own_clip(copied_preset, tmp_path, capsys):
    assert is_preset_dir(copied_preset) and not is_preset_dir(tmp_path)
    out = tmp_path / "x.npz"
    assert main(["generate", str(copied_preset), "--frames", "5", "--out", str(out)]) == 0
    assert out.is_file() and "generated 5 frames" in capsys.readouterr().out


def _entry(name, source, *, preset=False, run_dir=None):
    run = None if run_dir is None else SimpleNamespace(directory=Path(run_dir))
    return SimpleNamespace(name=name, source=source, preset=preset, run=run)


def test_evaluate_labels_a_run_dir_and_a_preset_of_one_name_apart():
    # the repro: `motionzoo evaluate runs/lstm3_long_small --preset lstm3_long_small`
    entries = [_entry("lstm3_long_small", "runs/lstm3_long_small", run_dir="runs/lstm3_long_small"),
               _entry("lstm3_long_small", "lstm3_long_small", preset=True),
               _entry("lstm3_small", "runs/b", run_dir="runs/b")]
    labels = [_unique_name(e, entries) for e in entries]
    assert labels == ["lstm3_long_small (run dir lstm3_long_small)", "lstm3_long_small (preset)",
                      "lstm3_small"]


def test_labels_stay_unique_when_even_the_origins_collide(copied_preset, tmp_path):
    twin = tmp_path / "lstm3_long_small"
    shutil.copytree(copied_preset, twin)
    entries = [_Entry(str(twin)), _Entry("lstm3_long_small", preset=True), _Entry(str(copied_preset))]
    labels = [_unique_name(e, entries) for e in entries]
    assert labels == ["lstm3_long_small (preset) #1", "lstm3_long_small (preset) #2", "my_preset"]


@pytest.mark.parametrize("value", ["-1", "99999999999999999999", "1.5", "abc"])
def test_a_bad_random_seed_names_seed_and_exits_2(value, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["train", "lstm1_small", "--synthetic", "--out", str(tmp_path / "r"), "--seed", value])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --seed: expected a whole number in [0, 4294967295], found {value!r}" in err
    assert not (tmp_path / "r").exists()


def _short_clip(tmp_path, n_frames: int) -> Path:
    from motionzoo.presets import preset_seed

    lines = preset_seed("lstm3_long_small").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("Frames:"))
    lines[at] = f"Frames: {n_frames}"
    path = tmp_path / "short.bvh"
    path.write_text("\n".join(lines[:at + 2 + n_frames]) + "\n")
    return path


def test_a_seed_shorter_than_the_window_is_told_so(tmp_path, capsys):
    # issue 21 #7: a 40-frame seed for a 60-frame window was told "use --start 0..0"
    clip = _short_clip(tmp_path, 40)
    code = main(["generate", "--preset", "lstm3_long_small", "--seed", str(clip), "--frames", "5",
                 "--out", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert code != 0 and not (tmp_path / "x.npz").exists()
    assert "is shorter than the model's window: it has 40 frames at 30 fps" in err
    assert "60-frame seed window; give a seed of at least 60 frames (2.00 s)" in err
    assert "--start" not in err
