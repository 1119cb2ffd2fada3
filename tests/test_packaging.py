"""What an sdist and a wheel carry: the zoo's YAMLs as real package data, read from an install."""
from __future__ import annotations

import shutil
import subprocess
import sys
import tarfile
import venv
import zipfile
from pathlib import Path

import pytest

import motionzoo

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGE_CONFIGS = REPO_ROOT / "motionzoo" / "zoo_configs"


def _copy_tree(dest: Path) -> Path:
    """The files a build reads, copied, so building leaves nothing in the checkout."""
    for name in ("setup.cfg", "pyproject.toml", "MANIFEST.in", "README.md", "CHANGELOG.md",
                 "CONTRIBUTING.md", "LICENSE"):
        if (REPO_ROOT / name).is_file():
            shutil.copy2(REPO_ROOT / name, dest / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("motionzoo", "zoo_configs"):
        shutil.copytree(REPO_ROOT / name, dest / name, symlinks=True, ignore=ignore)
    return dest


def _outer_site_dirs() -> list[str]:
    """The running interpreter's site directories (a virtualenv's own, not its base's)."""
    import site

    dirs = list(site.getsitepackages())
    if site.ENABLE_USER_SITE and Path(site.getusersitepackages()).is_dir():
        dirs.append(site.getusersitepackages())
    return [d for d in dict.fromkeys(dirs) if Path(d).is_dir()]


def _venv_seeing_this_site(env: Path) -> Path:
    """A fresh venv whose sys.path ends with this interpreter's site directories, so the wheel
    installed into it finds the dependencies the tests run with: inside a virtualenv,
    ``system_site_packages`` would give the base interpreter's site (no torch there), not the
    outer venv's. The directories are added as plain paths, so their ``.pth`` files (the
    outer editable install of motionzoo) are not run: the venv's own wheel is imported."""
    venv.EnvBuilder(system_site_packages=False, with_pip=False).create(env)
    python = env / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
    done = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True)
    inner = Path(done.stdout.strip())
    (inner / "_motionzoo_test_outer_site.pth").write_text("".join(f"{d}\n" for d in _outer_site_dirs()))
    return python


def test_the_test_venv_sees_this_interpreters_packages(tmp_path):
    python = _venv_seeing_this_site(tmp_path / "venv")
    check = "import sys, numpy, yaml; print(sys.prefix); print(numpy.__file__)"
    done = subprocess.run([str(python), "-c", check], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    prefix, numpy_file = done.stdout.split()
    assert Path(prefix) == tmp_path / "venv"
    import numpy

    assert Path(numpy_file) == Path(numpy.__file__)   # this interpreter's numpy, venv or not


def test_one_version_and_a_licence_file_that_matches_the_metadata():
    from setuptools.config.setupcfg import read_configuration

    meta = read_configuration(REPO_ROOT / "setup.cfg")["metadata"]
    assert meta["version"] == motionzoo.__version__
    assert meta["license"] == "MIT" and meta["license_files"] == ["LICENSE"]
    assert (REPO_ROOT / "LICENSE").read_text().startswith("MIT License\n")
    assert "CC BY-NC 4.0" in (REPO_ROOT / "LICENSE").read_text()   # the presets' weights


@pytest.mark.slow
def test_sdist_and_wheel_carry_the_zoo_configs_and_an_install_reads_them(tmp_path):
    (tmp_path / "src").mkdir()
    src = _copy_tree(tmp_path / "src")
    dist = tmp_path / "dist"
    dist.mkdir()
    build = ("import sys; from setuptools import build_meta as b; "
             "print(b.build_sdist(sys.argv[1]))")
    done = subprocess.run([sys.executable, "-c", build, str(dist)], cwd=src, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    sdist = dist / done.stdout.strip().splitlines()[-1]
    with tarfile.open(sdist) as tar:
        members = {m.name.split("/", 1)[1]: m for m in tar.getmembers() if "/" in m.name}
        safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
        tar.extractall(tmp_path / "unpacked", **safe)
    expected = sorted(p.name for p in PACKAGE_CONFIGS.glob("*.yaml"))
    for folder in ("motionzoo/zoo_configs", "zoo_configs"):
        names = sorted(n.rsplit("/", 1)[1] for n, m in members.items()
                       if n.startswith(folder + "/") and n.count("/") == folder.count("/") + 1)
        assert names == expected, folder
        assert not any(m.issym() for n, m in members.items() if n.startswith(folder))

    # the wheel, built from the sdist as pip does for a source install
    unpacked = next((tmp_path / "unpacked").iterdir())
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                           "-q", "-w", str(dist), str(unpacked)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    wheel = next(dist.glob("*.whl"))
    with zipfile.ZipFile(wheel) as archive:
        # one version (setup.cfg reads motionzoo.__version__) and the licence file in the wheel
        info = f"motionzoo-{motionzoo.__version__}.dist-info"
        metadata = archive.read(f"{info}/METADATA").decode()
        assert f"\nVersion: {motionzoo.__version__}\n" in metadata
        assert archive.read(f"{info}/licenses/LICENSE") == (REPO_ROOT / "LICENSE").read_bytes()
        for name in expected:
            data = archive.read(f"motionzoo/zoo_configs/{name}")
            assert data == (PACKAGE_CONFIGS / name).read_bytes(), name
        # the fused LSTM step is compiled from this source on the user's machine
        source = REPO_ROOT / "motionzoo" / "models" / "layers" / "_fused_lstm.cpp"
        assert archive.read("motionzoo/models/layers/_fused_lstm.cpp") == source.read_bytes()

    # installed beside the running interpreter's dependencies, run from outside the checkout
    python = _venv_seeing_this_site(tmp_path / "venv")
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                           "--no-deps", "--no-index", "-q", str(wheel)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    check = ("import motionzoo, sys; from motionzoo.models import ZOO_CONFIG_DIR, model_config, "
             "list_models; assert sys.prefix in motionzoo.__file__, motionzoo.__file__; "
             "assert sys.prefix in str(ZOO_CONFIG_DIR), ZOO_CONFIG_DIR; "
             "print(len(list_models()), model_config('lstm3')['architecture']['units'])")
    done = subprocess.run([str(python), "-c", check], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == [str(len(expected)), "1000"]


def test_the_tensorboard_extra_names_what_keras_needs_on_torch():
    from setuptools.config.setupcfg import read_configuration

    extras = read_configuration(REPO_ROOT / "setup.cfg")["options"]["extras_require"]
    assert extras["tensorboard"] == ["tensorboardX>=2.6"]
    import keras.src.callbacks.tensorboard as tb  # what it imports off TensorFlow

    assert "tensorboardX" in Path(tb.__file__).read_text()


def test_keras_tensorboard_callback_writes_events_with_the_extra(tmp_path):
    pytest.importorskip("tensorboardX", reason="pip install motionzoo[tensorboard]")
    import keras
    import numpy as np

    model = keras.Sequential([keras.Input((3,)), keras.layers.Dense(1)])
    model.compile("sgd", "mse")
    x = np.zeros((8, 3), "float32")
    model.fit(x, x[:, :1], validation_data=(x, x[:, :1]), epochs=2, verbose=0,
              callbacks=[keras.callbacks.TensorBoard(tmp_path, write_graph=False)])
    assert sorted(p.parent.name for p in tmp_path.rglob("events.out.tfevents.*")) == ["train", "validation"]
