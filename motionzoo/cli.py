"""The ``motionzoo`` command line: list, info, train, evaluate, generate, presets, datasets, demo.

Every command prints one clear line and exits non-zero on bad input, missing files or unwritable
output, without a traceback (``MOTIONZOO_DEBUG=1`` shows it). A long message is shortened in
the middle, so its end, which says what to do, stays.
"""
from __future__ import annotations

import argparse
import importlib.util
import itertools
import math
import os
import re
import sys
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from motionzoo import distributed, plots, synthesis
from motionzoo._io import load_yaml
from motionzoo.bvh import BVHError
from motionzoo.bvh.axes import UP_AXES
from motionzoo.conventions import missing_conventions
from motionzoo.data import MotionSequence
from motionzoo.data.sequence import turn_up_axis
from motionzoo.datasets import synthetic_skeleton
from motionzoo.demo import DEMO_MODELS, run_demo
from motionzoo.evaluation import evaluate_models
from motionzoo.export import GENERATED_FORMATS, STREAMED_FORMATS, save_generated, stream_generated
from motionzoo.models import build, list_models, model_config, valid_overrides
from motionzoo.models.registry import ConfigError
from motionzoo.presets import describe, is_preset_dir, list_presets, load, preset_card, preset_seed
from motionzoo.runs import (
    RunError,
    TrainingInterrupted,
    check_writable,
    data_fingerprint,
    describe_run,
    held_out_seed,
    load_run,
    overlap_lines,
    read_splits,
    run_splits,
    train_run,
)
from motionzoo.synthesis import generate, prepare_seed

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

_EPILOG = {
    "list": """examples:
  motionzoo list
  motionzoo list 'lstm3*'""",
    "info": """examples:
  motionzoo info lstm3
  motionzoo info runs/lstm3      # a run: its epochs and its train / val / test files and frames""",
    "train": """examples:
  motionzoo train lstm3_small --synthetic --out runs/lstm3_small --epochs 5
  motionzoo train lstm3 --data ../shared/data/bvh/cmu_bvh11 --out runs/cmu_lstm3 units=256
  motionzoo train my_model.yaml --data mocap/ --out runs/mine --time-budget 600
  motionzoo train lstm3 --out runs/cmu_lstm3 --resume      # continue an interrupted run
  motionzoo train lstm3 --out runs/cmu_lstm3 --resume --epochs 200   # train a finished run longer
  motionzoo train lstm3 --data mocap/ --out runs/cmu_lstm3 --overwrite  # replace a run
  motionzoo train lstm3_small --synthetic --out runs/ddp --devices 2   # 2 processes, this machine
  torchrun --nnodes 2 --nproc-per-node 4 --node-rank 0 --master-addr 10.0.0.1 --master-port 29500 \
      -m motionzoo train lstm3 --data /data/mocap --out /shared/runs/lstm3   # 8 processes, 2 machines

overrides are KEY=VALUE pairs of the entry's architecture/data fields (motionzoo info NAME),
plus learning_rate, optimizer and loss; values are read as YAML (units=256, window=100).
--resume continues with the run's own settings; settings that differ from the run's are refused
(--epochs and --patience may change).""",
    "evaluate": """examples:
  motionzoo evaluate runs/lstm1 runs/lstm2 runs/lstm3 --out eval/ --n-frames 400
  motionzoo evaluate runs/* --data ../shared/data/bvh/cmu_bvh11 --out eval/ --n-seeds 50
  motionzoo evaluate --preset lstm3_long_small --preset lstm3_small --data takes/ --out eval/
  motionzoo evaluate runs/lstm3 --preset lstm3_long_small --out eval/ --n-seeds 50""",
    "generate": """examples:
  motionzoo generate --preset lstm3_long_small --frames 1000 --out walk.gif     # its own seed clip
  motionzoo generate --preset lstm3_long_small --seed walk.bvh --frames 1000 --out walk.gif
  motionzoo generate runs/lstm3 --seed walk.bvh --frames 400 --out walk_continued.bvh
  motionzoo generate runs/lstm3/model.keras --seed walk.bvh --frames 400 --out walk.bvh
  motionzoo generate runs/lstm3 --seed walk.bvh --start 120 --frames 240 --out walk.gif
  motionzoo generate runs/lstm3 --seed walk.bvh --frames 400 --out walk.npz
  motionzoo generate --preset lstm3_long_small --frames 400 --fix-feet --out walk.bvh   # feet locked
  motionzoo generate --preset lstm3_long_small_cond --label content=walk-left --label style=proud --out p.gif
  motionzoo generate --preset lstm3_long_small --path "0,0 300,0 300,300" --frames 600 --out path.gif""",
    "presets": """examples:
  motionzoo presets
  motionzoo generate --preset lstm3_long_small --seed walk.bvh --frames 1000 --out walk.gif""",
    "demo": """examples:
  motionzoo demo --out demo_out
  motionzoo demo --out demo_out --minutes 3""",
    "datasets": """examples:
  motionzoo datasets list
  motionzoo datasets path bandai_namco_1        # the folder to place its files in by hand (offline)
  motionzoo datasets verify bandai_namco_1      # check them against the pinned sha256
  motionzoo datasets verify bandai_namco_1 --repair   # move failing files aside (load fetches them)""",
}


class CLIError(Exception):
    """A usage problem reported as one line."""


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (the usage is one --help away)."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(EXIT_USAGE, f"{self.prog}: error: {' '.join(message.split())} "
                              f"(see {self.prog} --help)\n")


def _parse_value(text: str) -> Any:
    for number in (int, float):  # YAML 1.1 reads "1e-4" as a string
        try:
            return number(text)
        except ValueError:
            pass
    try:
        return load_yaml(text)
    except yaml.YAMLError:
        return text


def parse_overrides(pairs: Sequence[str]) -> dict[str, Any]:
    """``["units=256", "window=100"]`` -> ``{"units": 256, "window": 100}``."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise CLIError(f"override {pair!r} is not KEY=VALUE (e.g. units=256)")
        out[key.strip().replace("-", "_")] = _parse_value(value)
    return out


def _held_out(text: str) -> int | float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value < 0 or (value >= 1 and value != int(value)):
        raise argparse.ArgumentTypeError(f"expected a window count or a fraction in (0, 1), found {text!r}")
    return int(value) if value >= 1 or value == 0 else value


def _views(text: str) -> tuple[str, ...]:
    """--view: comma-separated views of a .gif/.mp4, each one of plots.VIEWS."""
    views = tuple(v.strip().lower() for v in text.split(",") if v.strip())
    bad = [v for v in views if v not in plots.VIEWS]
    if bad or not views:
        raise argparse.ArgumentTypeError(f"expected one or more of {', '.join(plots.VIEWS)} (comma-"
                                         f"separated, e.g. front,top), found {text!r}")
    return views


_views.__name__ = "views"


def _whole_number(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, found "
                                             f"{text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, found {text!r}")
        return value

    parse.__name__ = f"whole number >= {minimum}"
    return parse


_MAX_SEED = 2**32 - 1   # numpy's and keras.utils.set_random_seed's range


def _random_seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= _MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a whole number in [0, {_MAX_SEED}], found {text!r}")
    return value


_random_seed.__name__ = "random seed"


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1], found {text!r}")
    return value


def _add_sampling(p: argparse.ArgumentParser, sample_help: str, state_help: str) -> None:
    """--sample, --temperature and --random-state (generate and evaluate)."""
    p.add_argument("--sample", action="store_true", help=sample_help)
    p.add_argument("--temperature", type=float, default=None, metavar="T",
                   help="with --sample: scales the spread (> 0; default the model's "
                        "generation.temperature, else 1.0)")
    p.add_argument("--random-state", type=_whole_number(0), default=None, metavar="S",
                   help="with --sample: " + state_help)


def _add_joint_map(p: argparse.ArgumentParser, default: str = "") -> None:
    from motionzoo.data.joint_map import builtin_joint_maps

    p.add_argument("--joint-map", default=None, metavar="MAP",
                   help=f"rename the joints first: {', '.join(builtin_joint_maps())} (built-in "
                        f"maps onto one canonical set) or a YAML file of 'old name: new name' "
                        f"lines{default}")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}")
    return value


_OVERRIDE = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*=")


def _is_override(text: str) -> bool:
    return bool(_OVERRIDE.match(text)) and not Path(text).exists()


def _writable_dir(path: str | os.PathLike) -> Path:
    try:
        return check_writable(Path(path))
    except RunError as error:
        raise CLIError(str(error)) from None


def _creatable_dir(path: str | os.PathLike) -> Path:
    """``path``, checked to be a directory that exists and takes files, or that can be created;
    not created yet, so that a command that fails later leaves nothing behind."""
    path = Path(path)
    if path.exists():
        return _writable_dir(path)
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise CLIError(f"cannot write to directory {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CLIError(f"cannot write to directory {path}: {parent} is not writable")
    return path


def _example_skeleton():
    return synthetic_skeleton()


def _param_count(name: str, width: bool = False) -> int | tuple[int, int]:
    """Parameters of entry ``name`` for the paper's 64 joints in its representation (and, with
    ``width``, the values per frame it then takes)."""
    # Counting needs shapes only: zeros initialisers skip the costly orthogonal (QR) draws.
    valid = set(valid_overrides(model_config(name)))
    fast = {k: "zeros" for k in ("kernel_initializer", "recurrent_initializer",
                                 "output_kernel_initializer") if k in valid}
    model = build(name, skeleton=_example_skeleton(), compile=False, **fast)
    count = int(model.count_params())
    return (count, int(model.input_dim)) if width else count


def _shorten(text: str, width: int = 1000) -> str:
    """``text`` on one line of at most about ``width`` characters, cut in the middle (at word
    boundaries, marked ``[...]``), so that its end, where messages say what to do, stays."""
    text = " ".join(str(text).split())
    if len(text) <= width:
        return text
    head = text[:width * 2 // 5].rsplit(" ", 1)[0]
    tail = text[len(text) - (width - len(head) - 7):].split(" ", 1)[-1]
    return f"{head} [...] {tail}"


def _one_line(text: str) -> str:
    text = " ".join(str(text or "").split())
    return text.split(". ")[0].rstrip(".")


# ------------------------------------------------------------------ commands
def cmd_list(args: argparse.Namespace) -> int:
    names = list_models(args.pattern)
    if not names:
        raise CLIError(f"no zoo entry matches {args.pattern!r}; try 'motionzoo list'")
    width = max(len(n) for n in names)
    print(f"{'name':<{width}}  {'params (64 joints)':>18}  description")
    for name in names:
        params = _param_count(name)
        print(f"{name:<{width}}  {params:>18,}  {_one_line(model_config(name).get('description'))}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    if Path(args.name).is_dir():   # a run directory
        print(describe_run(args.name))
        return 0
    config = model_config(args.name)
    print(yaml.safe_dump(config, sort_keys=False).rstrip())
    count, width = _param_count(args.name, width=True)
    print(f"# parameters for 64 joints ({width} values per frame in its representation): {count:,}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    try:
        return _train(args)
    except (distributed.PeerStopped, KeyboardInterrupt) as stop:
        if distributed.world().rank == 0:
            raise
        # another process stopped the run and says why; this one ends quietly
        return EXIT_INTERRUPTED if isinstance(stop, KeyboardInterrupt) else 1
    finally:
        distributed.teardown()


def _train(args: argparse.Namespace) -> int:
    if not args.resume and not args.synthetic and not args.data:
        raise CLIError("pass --data DIR_OR_FILES or --synthetic (or --resume an existing run)")
    if args.data and args.synthetic:
        raise CLIError("pass either --data or --synthetic, not both")
    if args.resume and args.overwrite:
        raise CLIError("pass either --resume (continue the run) or --overwrite (replace it), not both")
    for item in args.data or []:
        if not Path(item).exists():
            raise CLIError(f"--data {item}: the file or directory does not exist")
    out = Path(args.out)   # train_run makes it, and removes it again when it refuses the run
    overrides = parse_overrides(args.overrides)
    if args.up is not None:   # recorded in the run's config (data.up_axis), so evaluation reads alike
        overrides["up_axis"] = args.up
    try:
        run = train_run(args.model, out, data=args.data or None, synthetic=args.synthetic,
                        epochs=args.epochs, patience=args.patience, resume=args.resume,
                        overwrite=args.overwrite, overrides=overrides, seed=args.seed,
                        cm_per_unit=args.cm_per_unit, time_budget=args.time_budget,
                        val=args.val, test=args.test, by=args.split_by, joints=args.joints,
                        joint_map=args.joint_map, min_shared=args.min_shared,
                        quality_frames=args.quality_frames, quality_seeds=args.quality_seeds,
                        labels=args.labels, verbose=args.verbose)
    except TrainingInterrupted as interrupt:
        devices = os.environ.get(distributed.DEVICES_ENV)
        hint = (f"; continue with: motionzoo train {args.model} --out {out} --resume"
                + (f" --devices {devices}" if devices else "") if interrupt.resumable else "")
        if distributed.world().rank == 0:
            print(f"\nmotionzoo: {interrupt}{hint}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if run is None or distributed.world().rank > 0:   # rank 0 reports for the whole run
        return 0
    total, trained = run.metrics.get("epochs"), run.trained_epochs
    if trained == 0:   # a resume with nothing left to train (it said why)
        print(f"nothing trained: {out} holds {run.name} after {total} epochs")
    else:
        trained = total if trained is None else trained
        print(f"trained {run.name} for {trained} epochs"
              + (f" ({total} in all)" if total is not None and total != trained else "") + f" -> {out}")
    for line in _kept_summary(run.metrics):
        print(f"  {line}")
    print(f"  model: {out / 'model.keras'}   history: {out / 'history.csv'}")
    return 0


def _kept_summary(metrics: dict) -> list[str]:
    """The epoch kept in model.keras and the last epoch (last.keras), 1-based, with figures."""
    def figures(values: dict) -> str:
        items = sorted(values.items(), key=lambda kv: kv[0] != "val_loss")   # val_loss first
        return ", ".join(f"{k}={v:.4g}" for k, v in items if isinstance(v, float) and k.startswith("val_"))

    kept, last = metrics.get("kept_epoch"), metrics.get("last_epoch")
    if kept is None or not isinstance(last, dict):   # a metrics.json from before kept epochs
        return [figures(metrics)] if figures(metrics) else []
    rule = f"lowest {metrics['monitor']}" if metrics.get("monitor") else "the best"
    if kept == last.get("epoch"):
        return [f"model.keras = last.keras: epoch {kept} ({rule}): {figures(metrics)}".rstrip(": ")]
    return [f"model.keras: epoch {kept} ({rule}): {figures(metrics)}".rstrip(": "),
            f"last.keras: epoch {last.get('epoch')} (the last): {figures(last)}".rstrip(": ")]


class _Entry:
    """One model to evaluate: a run directory, a ``.keras`` file or a preset."""

    def __init__(self, source: str, *, preset: bool = False):
        self.source, self.run, self.preset = source, None, preset
        if preset:
            self.model, self.name = load(source), source
        else:
            path = Path(source)
            if not path.exists():
                raise CLIError(f"{source}: the run directory or model file does not exist")
            if is_preset_dir(path):   # a copied preset: what motionzoo.load and --preset take
                self.preset = True
                self.model, self.name = load(path), path.name
            elif path.is_dir():
                self.run = load_run(path)
                self.model, self.name = self.run.model, self.run.name
            else:
                self.model, self.name = load(path), path.stem
        self.conventions = getattr(self.model, "conventions", None)
        if self.run is None and self.conventions is None:
            raise CLIError(str(missing_conventions(f"{source}: the model", "evaluate needs them")))

    @property
    def window(self) -> int:
        return self.run.window if self.run is not None else int(self.conventions.window)

    @property
    def representation(self) -> Any:
        return self.run.representation if self.run is not None else self.conventions.representation


def _evaluation_data(entries: Sequence[_Entry], data: Sequence[str] | None, joint_map: Any = None,
                     up: str = "auto"):
    """Seeds for evaluation: --data files (joints renamed by ``joint_map``, default the first
    run's; standing along ``up``, detected for "auto", and turned into the model's up axis),
    else the first run's own test split."""
    if data:
        test = _evaluation_files(entries, data, joint_map, up)
        model_up = getattr(entries[0].conventions, "up_axis", None) or "y"
        turn_up_axis(test, model_up)
        return test
    return _evaluation_files(entries, data, joint_map, up)


def _needed_joint_map(joint_map: Any, entry: "_Entry", source: Any) -> Any:
    """``joint_map``, or None where the data's (first) file already names every joint of the
    model as the model does: the map would only rename them away (``--joint-map auto`` on
    Bandai-Namco takes for the Bandai-trained presets)."""
    skeleton = getattr(entry.conventions, "skeleton", None)
    if skeleton is None:
        return joint_map
    from motionzoo.bvh import read_bvh
    from motionzoo.data.joint_map import map_to
    from motionzoo.data.sources import resolve_paths

    paths = resolve_paths(source) or []
    if not paths:
        return joint_map
    motion = read_bvh(paths[0])
    if set(skeleton.names) <= set(motion.skeleton.names):
        return None
    if joint_map is None:   # named as another family names them: the known families' map, as generate
        return map_to(motion.skeleton.names, skeleton.names)
    return joint_map


def _evaluation_files(entries: Sequence[_Entry], data: Sequence[str] | None, joint_map: Any,
                      up: str):
    try:
        return _read_evaluation_files(entries, data, joint_map, up)
    except ValueError as error:   # the joints asked for are the first model's: say so
        if "joints asked for are not in it" not in str(error):
            raise
        name = entries[0].name
        message = str(error).replace("joints asked for", f"joints of the model {name}")
        if ": another skeleton" not in message:
            raise CLIError(message) from None
        tried = ("also under the known families' names (--joint-map auto, tried)"
                 if joint_map in (None, "auto") else f"also with --joint-map {joint_map}")
        raise CLIError(f"{message.split(': another skeleton')[0]}: another skeleton, {tried}. Evaluate "
                       f"{name} on takes of its own skeleton, rename the files' joints with a map of "
                       f"your own (--joint-map map.yaml), or train a model on this skeleton (motionzoo "
                       f"train ENTRY --data FILES)") from None


def _read_evaluation_files(entries: Sequence[_Entry], data: Sequence[str] | None, joint_map: Any,
                           up: str):
    first = entries[0]
    if joint_map is None and first.run is not None:
        joint_map = first.run.training.get("joint_map")
    if data:
        for item in data:
            if not Path(item).exists():
                raise CLIError(f"evaluation data {item} does not exist")
        source = [str(s) for s in data] if len(data) > 1 else str(data[0])
        joint_map = _needed_joint_map(joint_map, first, source)
        # a conditioned model continues each seed as its take's labels: read them the model's way
        conditioned = next((e.model.conditioning for e in entries
                            if getattr(e.model, "conditioning", None) is not None), None)
        labels = None if conditioned is None else conditioned.labels
        if first.run is not None:
            return MotionSequence(source, window=first.window,
                                  step=int(first.run.config["data"].get("step", 100)), shuffle=False,
                                  normalize=False, cm_per_unit=first.run.cm_per_unit,
                                  joints=_run_joints(first.run, first.conventions), joint_map=joint_map,
                                  min_shared=_recorded_min_shared(first.run), up_axis=up,
                                  fps=getattr(first.conventions, "fps", None),   # the model's rate
                                  labels=labels)
        conv = first.conventions
        joints = list(conv.skeleton.names) if conv.skeleton is not None else None
        return MotionSequence(source, window=first.window, step=first.window, shuffle=False,
                              normalize=False, cm_per_unit=conv.cm_per_unit, fps=conv.fps,
                              joints=joints, joint_map=joint_map, up_axis=up, labels=labels)
    run = next((e.run for e in entries if e.run is not None), None)
    if run is None:
        raise CLIError("pass --data (BVH files or folders to take seeds from): presets and .keras "
                       "files have no test split of their own")
    _, _, test = run_splits(run)
    if test is None or not test.n_windows:
        raise CLIError(f"the run {run.directory} has no test windows; pass --data")
    return test


def _run_joints(run: Any, conventions: Any = None) -> Any:
    """The joints to take from evaluation data: the run's, by name, when it selected some, in
    the order the model takes them (its conventions'; ``skeleton.bvh`` lists them in the
    file's depth-first order, which can differ)."""
    joints = run.training.get("joints")
    skeleton = getattr(conventions, "skeleton", None) or run.skeleton
    if joints is not None and skeleton is not None:
        return list(skeleton.names)
    return joints


def _recorded_min_shared(run: Any) -> float:
    value = run.training.get("min_shared")
    return 0.5 if value is None else float(value)


def _check_compatible(entry: _Entry, n_features: int, label: str) -> None:
    """``n_features``: 3J values of the global frames given to the model."""
    model = entry.model
    want = (int(model.inputs[0].shape[-1]) if getattr(model, "inputs", None)
            else getattr(model, "input_dim", None))
    rep = entry.representation
    if rep is not None:
        want = None if want is None else 3 * rep.n_joints
    if want is not None and want != n_features:
        joints = f"{want // 3} joints" if want % 3 == 0 else f"{want} features"
        raise CLIError(f"{label} has {n_features // 3} joints ({n_features} features) but the model "
                       f"in {entry.source} was trained on {joints}: use data with the training "
                       f"skeleton")


def cmd_evaluate(args: argparse.Namespace) -> int:
    entries = [_Entry(r) for r in args.runs] + [_Entry(p, preset=True) for p in args.preset or []]
    if not entries:
        raise CLIError("nothing to evaluate: pass run directories, .keras files or --preset NAME")
    out = _creatable_dir(args.out)   # made when there is something to write
    test = _evaluation_data(entries, args.data, args.joint_map, args.up)
    for entry in entries:
        _check_compatible(entry, 3 * test.n_joints, "the evaluation data")
    overlap = _overlap_check(entries, args.data, test, args.allow_overlap)
    models = {_unique_name(entry, entries): entry.model for entry in entries}  # models carry conventions
    try:
        report = evaluate_models(models, test, n_frames=args.n_frames, n_seeds=args.n_seeds,
                                 mode=args.mode, batch_size=args.batch_size,
                                 truth_frames=args.truth_frames,
                                 classifier=None if args.classifier is None else load(args.classifier),
                                 sample=args.sample, temperature=args.temperature,
                                 random_state=0 if args.random_state is None else args.random_state)
    except ValueError as error:
        if "is followed by" not in str(error) or args.truth_frames is not None:
            raise
        raise CLIError(f"{error}; or pass --truth-frames N to score the {args.n_frames} generated "
                       f"frames against the N real frames the takes have") from None
    if overlap:
        report.settings["overlap"] = overlap   # table.md and table.json say so
    out = _writable_dir(out)
    report.save(out)
    plots.save_figures(report, out)
    print(report.to_markdown())
    print(f"\nwrote {out / 'table.md'}, table.csv, table.json and fig1-4 PNGs in {out}")
    return 0


def _overlap_check(entries: Sequence[_Entry], data: Sequence[str] | None, test: Any,
                   allow: bool) -> list[str]:
    """Refuse scoring a model on frames it trained on (``--allow-overlap``: warn, and return the
    lines for the report): runs by their splits.json, presets by their card's training takes."""
    from motionzoo.data.splits import split_record

    if data:
        digests: dict = {}
        data_fingerprint([str(s) for s in data] if len(data) > 1 else str(data[0]), digests)
        held, label = split_record({"test": test}, digests=digests)["test"], "the --data files"
    else:
        first = next(e.run for e in entries if e.run is not None)
        held, label = read_splits(first.directory)["test"], f"the test split of {first.directory}"
    trainers = []
    for entry in entries:
        if entry.run is not None:
            try:
                trainers.append((str(entry.run.directory), read_splits(entry.run.directory)["train"]))
            except RunError as error:
                print(f"motionzoo evaluate: warning: cannot check {entry.run.directory} for "
                      f"training on the evaluation data: {error}", file=sys.stderr)
        elif entry.run is None and entry.source in list_presets():
            names = (preset_card(entry.source).get("training") or {}).get("train_files") or []
            trainers.append((f"preset {entry.source}", {"files": [
                {"file": n, "frames": [[0, 2**62]], "match": "name"} for n in names]}))
    lines = overlap_lines(held, label, trainers)
    if lines and not allow:
        raise CLIError("; ".join(lines) + ": those scores would not be on held-out data. Pass --data "
                       "with takes no model trained on, or --allow-overlap to score anyway (the "
                       "table then says so)")
    for line in lines:
        print(f"motionzoo evaluate: warning: {line}", file=sys.stderr)
    return lines


def _unique_name(entry: _Entry, entries: Sequence[_Entry]) -> str:
    """The entry's label in the report: its name, and where it came from when names collide,
    so that no model is ever dropped from a table (a run directory named like a preset, say)."""
    names = [e.name for e in entries]
    if names.count(entry.name) == 1:
        return entry.name

    def origin(e: _Entry) -> str:
        if e.preset:
            return "preset"
        if e.run is not None:
            return f"run dir {e.run.directory.name}"
        return Path(e.source).name

    label = f"{entry.name} ({origin(entry)})"
    same = [e for e in entries if e.name == entry.name and origin(e) == origin(entry)]
    return label if len(same) == 1 else f"{label} #{same.index(entry) + 1}"


def _mapped_seed(args: argparse.Namespace, model_names: Sequence[str] | None = None) -> Any:
    """--seed, its joints renamed by --joint-map (default: the run's recorded map), unless it
    already has every joint of ``model_names`` under the model's own names."""
    spec = args.joint_map
    config = Path(args.run) / "config.yaml" if args.run is not None else None
    if spec is None and config is not None and config.is_file():
        spec = ((load_yaml(config.read_text(encoding="utf-8")) or {}).get("training") or {}).get("joint_map")
    if spec is None:
        return args.seed
    from motionzoo.bvh import read_bvh
    from motionzoo.data.joint_map import map_motion

    motion = read_bvh(args.seed)
    if model_names is not None and set(model_names) <= set(motion.skeleton.names):
        return args.seed   # named as the model's joints already: a map would only rename them away
    mapped = map_motion(motion, spec, args.seed)
    return args.seed if mapped is motion else mapped   # the path: messages name the file


def _retargeted_seed(args: argparse.Namespace, model: Any) -> Any:
    """--seed carried over to the model's skeleton by bone directions (--retarget); the shape of
    its pelvis and shoulders from the model's ``reference_clip`` (a preset's clip, a run's
    held-out take)."""
    from motionzoo.bvh import read_bvh
    from motionzoo.data.retarget import RetargetError, retarget

    try:
        return retarget(read_bvh(args.seed), model, up_axis=args.up, where=args.seed)
    except RetargetError as error:
        raise CLIError(f"--retarget: {str(error).removeprefix('retarget: ')}") from None


def _root_path(text: str | None) -> Any:
    """--path: the waypoints, parsed and checked (units included), or None."""
    from motionzoo.control import PathError, parse_path

    if text is None:
        return None
    try:
        return parse_path(text)
    except PathError as error:
        raise CLIError(f"--path {text!r}: {str(error).removeprefix('--path: ')}") from None


def _sampling(args: argparse.Namespace) -> dict:
    """generate()'s sample / temperature / random_state from --sample, --temperature, --random-state."""
    if not args.sample and (args.temperature is not None or args.random_state is not None):
        raise CLIError("--temperature and --random-state choose how frames are drawn; add --sample "
                       "(a model with a stochastic output head)")
    return dict(sample=bool(args.sample),
                temperature=args.temperature,
                random_state=args.random_state)


def _requested_labels(args: argparse.Namespace, model: Any) -> dict | None:
    """--label FIELD=LABEL (repeated) as generate()'s labels=, checked against the model's."""
    if not args.label:
        labels = None
    else:
        labels = {}
        for item in args.label:
            field, sep, value = item.partition("=")
            if not sep or not field or not value:
                raise CLIError(f"--label {item!r}: expected FIELD=LABEL, e.g. --label content=run")
            if field in labels:
                raise CLIError(f"--label {field}= is given twice ({labels[field]!r} and {value!r})")
            labels[field] = value
    cond = getattr(model, "conditioning", None)
    try:
        if cond is not None:
            cond.ids(labels, 1, "--label")
        else:
            synthesis.label_schedule(model, labels, 1)
    except ValueError as error:
        message = str(error).replace("labels={", "--label FIELD=LABEL for each of {")
        raise CLIError(message.replace("generate: labels=", "--label")) from None
    return labels


def cmd_generate(args: argparse.Namespace) -> int:
    out = Path(args.out)
    _creatable_dir(out.parent if str(out.parent) else ".")   # made when the frames are there
    if out.suffix.lower() not in GENERATED_FORMATS:
        raise CLIError(f"--out {out}: expected a {', '.join(GENERATED_FORMATS)} file")
    if out.suffix.lower() == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise CLIError(f"--out {out}: writing video needs imageio-ffmpeg: pip install "
                       f"'motionzoo[video]' (or write a .gif)")
    if (args.run is None) == (args.preset is None):
        raise CLIError("pass a run directory or .keras file, or --preset NAME (motionzoo presets "
                       "lists them), not both")
    if args.seed is None and args.run is not None and is_preset_dir(args.run):
        args.seed = str(preset_seed(args.run))   # a preset directory continues its own clip too
    if args.seed is None and args.run is not None and Path(args.run).is_dir():
        try:   # a run continues a take it held out of training, as a preset its own clip
            path, first = held_out_seed(args.run)
        except RunError as error:
            raise CLIError(f"{error}: pass --seed FILE.bvh") from None
        args.seed, args.start = str(path), first + args.start
        print(f"no --seed: continuing {path} from frame {args.start}, held out of {args.run}'s training")
    if args.seed is None:
        if args.preset is None:
            raise CLIError("--seed FILE.bvh is needed with a .keras file (a run directory continues "
                           "a take it held out, a preset the clip it ships with, when --seed is left out)")
        args.seed = str(preset_seed(args.preset))
    if Path(args.seed).is_dir():
        raise CLIError(f"--seed {args.seed}: expected a BVH file, found a directory")
    if not Path(args.seed).is_file():
        raise CLIError(f"--seed {args.seed}: the seed file does not exist")
    source = args.preset if args.preset is not None else args.run
    if args.run is not None and not Path(args.run).exists():
        raise CLIError(f"{args.run}: the run directory or model file does not exist")
    model = load(source)
    conv = getattr(model, "conventions", None)
    if conv is None:
        raise CLIError(str(missing_conventions(f"{source}: the model", "a BVH seed needs them")))
    control = {"labels": _requested_labels(args, model), "path": _root_path(args.path)}
    try:
        with warnings.catch_warnings(record=True) as said:   # a renamed seed is a Motion: name its file
            warnings.simplefilter("always")
            try:
                names = conv.skeleton.names if conv.skeleton is not None else None
                seed, up = _mapped_seed(args, names), args.up
                if args.retarget:
                    seed, up = _retargeted_seed(args, model), conv.up_axis or "y"
                prepared = prepare_seed(model, seed, start=args.start, up_axis=up)
            finally:
                kept = list(said)
        for w in kept:
            warnings.warn(str(w.message).replace("seed Motion", args.seed), w.category, stacklevel=2)
    except ValueError as error:
        message = str(error).removeprefix("generate: ").replace("up_axis=", "--up ")
        message = message.replace("seed Motion", args.seed)   # a --joint-map-renamed seed
        if "different skeleton" in message:
            message = message.replace("from the model's", f"from the model in {source}")
            own = "(a preset's: motionzoo.presets.preset_seed(name))"
            if args.preset is not None:   # the clip the preset ships is one of its skeleton
                message = message.replace(own, "(leave out --seed for the preset's own clip)")
            elif Path(args.run).is_dir():   # without --seed: the run's first held-out take
                message = message.replace(own, "(leave out --seed for the run's first held-out take)")
            else:
                message = message.replace(own, "(one of the takes it was trained on)")
            # on the command line, its options rather than the Python calls
            message = message.replace(" (motionzoo.retarget(seed, model), --retarget)",
                                      " (--retarget)")
            message = message.replace("(motionzoo.data.joint_map.map_motion(seed, {'old': 'new', ...}), "
                                      "--joint-map map.yaml)", "(--joint-map map.yaml)")
        raise CLIError(message.replace("start must be in", "use --start")) from None
    seed, fps = prepared.frames, prepared.fps
    # arrays, not the Motion generate() returns for a Motion seed: .npz and .gif keep the
    # positions exactly as generated (BVH writing fits rotations to them). .bvh and .npz go
    # back into the seed's axes (and a .bvh keeps the seed's static rotations and rest);
    # the .gif is drawn upright, in the model's.
    if out.suffix.lower() in STREAMED_FORMATS and not args.fix_feet:
        # .bvh / .npz are written part by part: memory holds one part, the disk the whole take
        parts = synthesis.generate_chunks(model, seed[None], args.frames, chunk=synthesis.STREAM_CHUNK,
                                          mode=args.mode, **_sampling(args), **control)
        head = [seed[None]] if args.include_seed else []
        _writable_dir(out.parent if str(out.parent) else ".")
        stream_generated(out, (prepared.to_seed_axes(part[0]) for part in itertools.chain(head, parts)),
                         args.frames + (len(seed) if args.include_seed else 0),
                         seed_frames=len(seed) if args.include_seed else 0,
                         skeleton=prepared.seed_skeleton, fps=fps, cm_per_unit=conv.cm_per_unit,
                         reference=prepared.reference(args.include_seed))
    else:
        try:
            generated = generate(model, seed[None], args.frames, mode=args.mode,
                                 fix_feet=args.fix_feet, **_sampling(args), **control)[0]
        except ValueError as error:
            if args.fix_feet and "of memory is available" in str(error):
                raise CLIError(f"{str(error).removeprefix('generate: ')}. --fix-feet needs the whole "
                               f"take in memory (without it .bvh and .npz are written in parts)") from None
            raise
        whole = np.concatenate([seed, generated]) if args.include_seed else generated
        _writable_dir(out.parent if str(out.parent) else ".")
        gif = out.suffix.lower() in plots.VIDEO_FORMATS                # drawn: .gif or .mp4
        save_generated(out, whole if gif else prepared.to_seed_axes(whole),
                       seed_frames=len(seed) if args.include_seed else 0,
                       skeleton=prepared.skeleton if gif else prepared.seed_skeleton, fps=fps,
                       cm_per_unit=conv.cm_per_unit, reference=prepared.reference(args.include_seed),
                       views=args.view, up=conv.up_axis)
    if prepared.converted:
        print(f"the seed stands along {prepared.up_axis} (the model's up axis is "
              f"{prepared.model_up_axis}): generated in the model's axes, written back in the seed's")
    print(f"generated {args.frames} frames after frames {args.start}-{args.start + len(seed) - 1} "
          f"of {args.seed} (at {fps:g} fps) -> {out}")
    return 0


def cmd_presets(args: argparse.Namespace) -> int:
    names = list_presets()
    if not names:
        print("no presets are installed")
        return 0
    for name in names:
        card = preset_card(name)
        print(describe(name))
        row = (card.get("quality") or {}).get("table", {}).get(name, {})
        figures = ", ".join(f"{k} {row[k]:.3g}" for k in ("IJV_bones", "MID_avg", "err_400ms",
                                                            "retention_worst") if row.get(k) is not None)
        if card.get("kind") == "classifier":
            fields = (card.get("accuracy") or {}).get("fields", {})
            accuracy = ", ".join(f"{f} {v['take_accuracy']:.2f}" for f, v in fields.items())
            print(f"  held-out takes: accuracy {accuracy}")
            print(f"  try: motionzoo evaluate --preset lstm3_long_small --classifier {name} --data DIR; "
                  f"in Python motionzoo.classify({name!r}, 'take.bvh')")
            continue
        if figures:
            print(f"  test takes: {figures} (cm)")
        labels = ""
        if card.get("kind") != "classifier" and (card.get("config") or {}).get("architecture", {}).get(
                "label_embedding"):
            labels = " --label content=walk --label style=proud"
        print(f"  try: motionzoo generate --preset {name}{labels} --frames 1000 --out walk.gif")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    run_demo(_writable_dir(args.out), minutes=args.minutes, seed=args.seed)
    return 0


def cmd_datasets(args: argparse.Namespace) -> int:
    from motionzoo.data import download
    from motionzoo.data.corpora import get_corpus, list_datasets
    from motionzoo.data.sources import _short_list

    if args.action == "list":
        for name in list_datasets():
            corpus = get_corpus(name)
            folder = download.dataset_path(name, args.cache_dir)
            size = f", {corpus.size / 2**20:,.1f} MiB" if corpus.size else ""
            state = (f"complete in {folder}" if download._is_complete(folder, corpus)
                     else f"not loaded (folder {folder})")
            print(f"{name:<16} {len(corpus.files)} file(s){size}, "
                  f"{'sha256-pinned' if corpus.verified else 'UNVERIFIED'}; {state}; licence "
                  f"{corpus.licence}")
        return 0
    if args.name is None:
        raise CLIError(f"datasets {args.action} needs a dataset NAME (motionzoo datasets list names them)")
    if args.action == "path":
        print(download.dataset_path(args.name, args.cache_dir))
        return 0
    report = download.verify(args.name, cache_dir=args.cache_dir, repair=args.repair)
    total = len(report.ok) + len(report.missing) + len(report.bad)
    print(f"{report.name}: {len(report.ok)} of {total} file(s) in {report.folder} pass their check")
    moved = dict(report.moved)
    for path, expected, found in report.bad:
        print(f"  {path}: sha256 {found}, expected {expected}"
              + (f"; moved aside to {moved[path].name}" if path in moved else ""))
    for path in report.missing:
        print(f"  missing: {path}")
    if report.complete:
        return 0
    parts = [f"{len(report.missing)} file(s) missing ({_short_list(report.missing)})"] \
        if report.missing else []
    if report.bad:
        parts.append(f"{len(report.bad)} moved aside" if report.moved else
                     f"{len(report.bad)} failing the checksum, kept (--repair moves them aside)")
    raise CLIError(f"{report.name} in {report.folder}: {'; '.join(parts)}; motionzoo.datasets.load"
                   f"({report.name!r}) downloads what is missing, or place the files there by hand")


# ------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="motionzoo",
        description="Recurrent models of motion capture data (Khan et al. 2017): train, evaluate, "
                    "generate.",
        epilog="Start with: motionzoo generate --preset lstm3_long_small --seed walk.bvh "
               "--frames 1000 --out walk.gif (or motionzoo demo --out demo_out)",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_text, description=help_text, epilog=_EPILOG[name],
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    p = add("list", "List the zoo's entries with their parameter counts.")
    p.add_argument("pattern", nargs="?", default="*", help="shell-style name pattern (default: all)")
    p.set_defaults(func=cmd_list)

    p = add("info", "Show a zoo entry's full config, or a run directory's epochs and splits.")
    p.add_argument("name", help="zoo entry name, or a run directory")
    p.set_defaults(func=cmd_info)

    p = add("train", "Train a zoo entry (or a YAML config) into a run directory.")
    p.add_argument("model", help="zoo name or path to a YAML config")
    p.add_argument("--data", nargs="+", metavar="DIR_OR_FILE", help="BVH files or directories")
    p.add_argument("--synthetic", action="store_true", help="train on generated 64-joint data")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--epochs", type=_whole_number(1), default=None,
                   help="most epochs in all (default 100; early stopping ends sooner; on "
                        "--resume the run's)")
    p.add_argument("--patience", type=_whole_number(0), default=None,
                   help="EarlyStopping patience on val_loss (default 5; on --resume the run's)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its last checkpoint, with its settings")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a trained run already in --out (default: refuse)")
    p.add_argument("--time-budget", type=_positive, default=None, metavar="SECONDS",
                   help="stop training between epochs once the next epoch would not finish within "
                        "this many seconds (an epoch is never cut short; the first always finishes)")
    p.add_argument("--quality-frames", type=_whole_number(2), default=None, metavar="N",
                   help="frames MotionQuality generates per validation seed each epoch (default 60; "
                        "recorded in the run: --resume uses the run's)")
    p.add_argument("--quality-seeds", type=_whole_number(0), default=None, metavar="N",
                   help="validation seeds MotionQuality generates from (default 8; 0 turns it off; "
                        "recorded in the run: --resume uses the run's)")
    p.add_argument("--cm-per-unit", type=_positive, default=None,
                   help="centimetres per BVH unit, for IJV/MID in cm (default: unknown, so metrics are "
                        "in the data's units; 1 for --synthetic)")
    p.add_argument("--seed", type=_random_seed, default=None,
                   help=f"split and shuffle seed, 0..{_MAX_SEED} (default 0)")
    p.add_argument("--val", type=_held_out, default=None,
                   help="validation windows (an int) or fraction (default 500, or 0.1 for small data)")
    p.add_argument("--test", type=_held_out, default=None,
                   help="test windows (an int) or fraction (default 500, or 0.1 for small data)")
    p.add_argument("--split-by", choices=("window", "file"), default=None,
                   help="hold out windows (default) or whole files")
    p.add_argument("--joints", default=None,
                   help="'shared' keeps the joints all files share by name (mixed exporters)")
    _add_joint_map(p)
    p.add_argument("--up", default=None, choices=UP_AXES,
                   help="the data's up axis (default auto: the axis most files stand along, "
                        "detected from the skeleton; files standing along another are turned to it)")
    p.add_argument("--min-shared", type=_fraction, default=None, metavar="FRACTION",
                   help="--joints shared refuses to keep fewer than this fraction of the largest "
                        "skeleton's joints (default 0.5; 0 keeps any shared set)")
    p.add_argument("--labels", default=None, metavar="PRESET_OR_TABLE",
                   help="label fields per take: a preset (bandai, bandai_2: from the file names) "
                        "or a CSV/JSON table (file,FIELD,...); default the entry's data.labels. "
                        "Recorded in the run; classifier_gru trains on them")
    p.add_argument("--verbose", type=int, default=1, choices=(0, 1, 2),
                   help="as Keras' fit: 0 silent, 1 progress bars (default; one line per stage "
                        "and epoch when the output is not a terminal), 2 one line per stage and epoch")
    p.add_argument("--devices", type=_whole_number(1), default=None, metavar="N",
                   help="data-parallel training in N processes on this machine (torch's "
                        "launcher; batch_size is the global batch); across machines use torchrun "
                        "-m motionzoo train ... instead. At most one per GPU (CUDA) or CPU core")
    p.add_argument("--oversubscribe", action="store_true",
                   help="with --devices: allow more processes than GPUs / CPU cores (with a warning)")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="config overrides")
    p.set_defaults(func=cmd_train)

    p = add("evaluate", "Table 1 and Figs. 1-3 for runs, .keras models or presets plus ground truth.")
    p.add_argument("runs", nargs="*", metavar="RUN_OR_MODEL",
                   help="run directories or .keras files")
    p.add_argument("--preset", action="append", metavar="NAME",
                   help="a pretrained preset to evaluate too (repeatable; motionzoo presets lists them)")
    p.add_argument("--data", nargs="+", metavar="DIR_OR_FILE",
                   help="BVH data to take seeds from (default: the first run's test split; "
                        "needed for presets and .keras files alone)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--n-frames", type=_whole_number(1), default=400,
                   help="frames generated per seed (paper: 400)")
    p.add_argument("--n-seeds", type=_whole_number(1), default=500, help="seed windows (paper: 500)")
    p.add_argument("--classifier", default=None, metavar="RUN_OR_KERAS",
                   help="a motion classifier (a classifier_gru run, its .keras file or a preset) "
                        "adding acc_<field>, fid, diversity and multimodality_<field> (README, "
                        "Metrics); the label asked of each seed's continuation is its file's")
    p.add_argument("--mode", default="auto", choices=("auto", "stateful", "window"))
    _add_sampling(p, "models with a stochastic output head generate by drawing every frame (the "
                     "others as before)", "the draws' seed (default 0: the same table every run)")
    p.add_argument("--batch-size", type=_whole_number(1), default=32)
    p.add_argument("--allow-overlap", action="store_true",
                   help="score a model even on frames it trained on (refused by default); the "
                        "table records it")
    p.add_argument("--truth-frames", type=_whole_number(1), default=None, metavar="N",
                   help="frames of real continuation each seed needs (default --n-frames): short "
                        "takes score --n-frames of generation against their N real frames")
    _add_joint_map(p, "; applied to --data (default: the first run's map)")
    p.add_argument("--up", default="auto", choices=UP_AXES,
                   help="the --data files' up axis (default auto: detected from the skeleton); "
                        "they are turned into the model's")
    p.set_defaults(func=cmd_evaluate)

    p = add("generate", "Continue a BVH seed with a trained run or a preset; write BVH, GIF, MP4 or NPZ.")
    p.add_argument("run", metavar="RUN_DIR", nargs="?", default=None,
                   help="run directory or .keras file (or use --preset)")
    p.add_argument("--preset", default=None, metavar="NAME",
                   help="a pretrained preset shipped with motionzoo (motionzoo presets lists them)")
    p.add_argument("--seed", default=None, metavar="FILE.bvh",
                   help="BVH file the seed window comes from (default: with --preset the clip the "
                        "preset ships, with a run directory the first take of its test split; both "
                        "held out of training)")
    p.add_argument("--start", type=_whole_number(0), default=0,
                   help="first frame of the seed window (without --seed: counted from the held-out "
                        "part's first frame)")
    p.add_argument("--frames", type=_whole_number(1), default=400, help="frames to generate")
    p.add_argument("--out", required=True, help="output file: .bvh, .gif, .mp4 (pip install "
                   "'motionzoo[video]') or .npz")
    p.add_argument("--view", type=_views, default=("front", "side", "top"), metavar="VIEWS",
                   help="views of a .gif/.mp4, comma-separated: front, side, top (orthographic), "
                        "3d (perspective); default front,side,top")
    p.add_argument("--mode", default="auto", choices=("auto", "stateful", "window"))
    _add_sampling(p, "draw every frame from the model's stochastic output head (output_head: "
                     "gaussian or mdn) instead of taking its mean",
                  "an integer that makes the draws reproducible")
    p.add_argument("--fix-feet", action="store_true",
                   help="lock planted feet in the generated frames with two-bone leg IK (bone "
                        "lengths kept; contacts from the seed; see motionzoo.feet)")
    p.add_argument("--label", action="append", default=[], metavar="FIELD=LABEL",
                   help="what a conditioned model (e.g. lstm3_long_small_cond) generates, one per "
                        "field: --label content=run --label style=old")
    p.add_argument("--path", default=None, metavar="WAYPOINTS",
                   help="a root path the character follows (a 'local' model): waypoints in cm on "
                        "the ground, from where the seed ends, e.g. --path \"0,0 300,0 300,300\"")
    p.add_argument("--up", default="auto", choices=UP_AXES,
                   help="the seed's up axis (default auto: detected from its skeleton; Blender "
                        "writes z)")
    _add_joint_map(p, " for the seed (default: the run's map)")
    p.add_argument("--retarget", action="store_true",
                   help="carry a seed of another rig (CMU, Mixamo, LAFAN1, Unreal Engine) over to "
                        "the model's skeleton by bone directions, so a preset continues it; written "
                        "on the model's skeleton (motionzoo.retarget)")
    p.add_argument("--no-seed", dest="include_seed", action="store_false",
                   help="write only the generated frames (default: seed, then generated)")
    p.set_defaults(func=cmd_generate)

    p = add("datasets", "The public corpora motionzoo.datasets.load fetches: list them, show a "
                        "corpus's folder, verify its files.")
    p.add_argument("action", choices=("list", "path", "verify"))
    p.add_argument("name", nargs="?", default=None, metavar="NAME", help="a corpus (for path, verify)")
    p.add_argument("--repair", action="store_true",
                   help="verify: move files that fail their sha256 check aside (load fetches them again)")
    p.add_argument("--cache-dir", default=None, metavar="DIR",
                   help="the cache root (default $MOTIONZOO_DATA, else ~/.keras/datasets)")
    p.set_defaults(func=cmd_datasets)

    p = add("presets", "List the pretrained presets shipped with motionzoo, with their quality.")
    p.set_defaults(func=cmd_presets)

    p = add("demo", f"The embedded default: synthetic data, {len(DEMO_MODELS)} models "
                    f"({', '.join(m[0] for m in DEMO_MODELS)}), Table 1, figures, GIF, BVH.")
    p.add_argument("--out", default="demo_out", help="output directory (default demo_out)")
    p.add_argument("--minutes", type=_positive, default=5.0, help="training time for all models together")
    p.add_argument("--seed", type=_random_seed, default=0, help=f"random seed, 0..{_MAX_SEED}")
    p.set_defaults(func=cmd_demo)
    return parser


def _known_errors() -> tuple[type[BaseException], ...]:
    return (CLIError, BVHError, ConfigError, RunError, distributed.DistributedError, ValueError,
            OSError)


def _without_devices(argv: Sequence[str]) -> list[str]:
    out, skip = [], False
    for item in argv:
        if skip:
            skip = False
        elif item == "--devices":
            skip = True
        elif not item.startswith("--devices=") and item != "--oversubscribe":
            out.append(item)
    return out


def _launch_devices(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``train --devices N``: the same command in N processes (one process: in this one)."""
    if os.environ.get("WORLD_SIZE") not in (None, "", "1"):
        print(f"motionzoo {args.command}: error: --devices starts its own processes; under "
              f"torchrun (WORLD_SIZE={os.environ['WORLD_SIZE']}) leave it out", file=sys.stderr)
        return EXIT_USAGE
    try:
        warning = distributed.check_devices(args.devices,
                                            oversubscribe=getattr(args, "oversubscribe", False))
    except distributed.DistributedError as error:
        print(f"motionzoo {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    if warning:
        print(f"motionzoo {args.command}: warning: {warning}", file=sys.stderr)
    child = _without_devices(argv)
    if args.devices == 1:
        return main(child)
    return distributed.launch(child, args.devices)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``motionzoo`` console script; returns the exit status."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    # KEY=VALUE overrides may stand anywhere after `train MODEL`, also after options, even
    # right after --data's paths (which would otherwise swallow them).
    if getattr(args, "command", None) == "train":
        args.overrides += [e for e in extra if "=" in e and not e.startswith("-")]
        extra = [e for e in extra if not ("=" in e and not e.startswith("-"))]
        if args.data:
            args.overrides += [d for d in args.data if _is_override(d)]
            args.data = [d for d in args.data if not _is_override(d)]
    if extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "command", None):
        parser.print_help()
        return EXIT_USAGE
    if getattr(args, "devices", None):
        return _launch_devices(args, list(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("\nmotionzoo: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - one clear line, never a traceback
        if os.environ.get("MOTIONZOO_DEBUG"):
            raise
        if not isinstance(error, _known_errors()):
            message = f"{type(error).__name__}: {error}"
        else:
            message = str(error) or type(error).__name__
        first = message.strip().splitlines()[0] if message.strip() else type(error).__name__
        print(f"motionzoo {args.command}: error: {_shorten(first)}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
