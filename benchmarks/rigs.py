"""The long-horizon recipe on other rigs (issue 18 section 5): bones, retention, MID per family.

Trains ``lstm3_long_small`` (as shipped, or with overrides such as ``bone_loss=0.1``)
for a fixed number of epochs on one rig family, then generates 400 frames from held-out seeds and prints
IJV_bones, the IJV of every link with its depth along the chain (links from the root: where
the bones drift), retention per 100-frame block, MID against the data's, and a 10,000-frame
run (finite, retention per 1000 frames). Results go to ``OUT/<tag>/rigs.json``.

Families (data from $MOTIONZOO_BVH_DIR, default ../shared/data/bvh):

- ``cmu``: cmu_bvh11 (subject 131) + cmu_fairmotion (01_01) + xia_deep_motion_editing,
  joint_map auto, joints shared, resampled to 30 fps, 5.644 cm per unit; ``131_03`` held out
  for test (about 1,530 training frames at 30 fps).
- ``bandai_small``: Bandai-Namco's training takes of ``benchmarks/quality.py``'s split (seed 0),
  cut at random (seed 0) to the CMU family's training size; tested on the same 26 held-out takes
  as the shipped figures. Separates "another rig" from "too little data".
- ``bandai``: all 148 training takes (the shipped setting; 15 minutes there).

``--drop-fingers`` keeps every joint but the CMU hand's finger joints (FingerBase, Index, Thumb).

``--phases`` (``cmu`` only) trains on every 30 fps sampling of the 120 fps takes instead of one:
each training take becomes 4 takes, frames 0, 4, 8, ..., then 1, 5, 9, ... (written as BVH
under ``OUT/_phases``), so the corpus has 4 times the frames, all of them real. The held-out take
stays one sampling. Validation windows (by window) then have near-copies in training.

``--parent-relative`` is an experiment, not a library option: for this process only, the
``local`` representation's joint block holds every joint relative to its parent (the pelvis
stays as it is) instead of relative to the pelvis (:class:`ParentRelative`, patched in where
the library builds the representation). Runs trained so are only usable in the same mode.

Run (a few minutes per run on 2 CPU cores, plus about a minute of evaluation):
    python benchmarks/rigs.py --family cmu --tag cmu_base --epochs 80
    python benchmarks/rigs.py --family cmu --tag cmu_bone --epochs 80 bone_loss=0.1
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import motionzoo  # noqa: F401  (torch backend, flush denormals)
from motionzoo import metrics
from motionzoo.data import MotionSequence
from motionzoo.data.representation import LocalRepresentation
from motionzoo.data.splits import file_split
from motionzoo.evaluation import GROUND_TRUTH, evaluate_models
from motionzoo.runs import load_run, train_run
from motionzoo.synthesis import generate

DATA = Path(os.environ.get("MOTIONZOO_BVH_DIR",
                           Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"))
ENTRY = "lstm3_long_small"
WINDOW, TRUTH = 60, 60
CMU_CM_PER_UNIT = 5.644
FINGERS = ("FingerBase", "HandIndex", "HandThumb", "Thumb", "Index")


class ParentRelative(LocalRepresentation):
    """The local representation with each kept joint relative to its parent (the pelvis and
    the root motion as in ``local``): normalised, a joint's coordinates then spread as far as
    its own bone turns, not as far as the whole chain above it reaches."""

    def _rel(self, f: np.ndarray) -> np.ndarray:
        nk, kp = len(self.kept), self.kept_parents
        P = f[..., :3 * nk].reshape(f.shape[:-1] + (nk, 3))
        R = P.copy()
        has = kp >= 0
        R[..., has, :] = P[..., has, :] - P[..., kp[has], :]
        return np.concatenate([R.reshape(f.shape[:-1] + (3 * nk,)), f[..., 3 * nk:]], axis=-1)

    def _abs(self, f: np.ndarray) -> np.ndarray:
        nk, kp = len(self.kept), self.kept_parents
        P = np.array(f[..., :3 * nk].reshape(f.shape[:-1] + (nk, 3)))
        for k in range(nk):                       # parents come first: a walk down the chain
            if kp[k] >= 0:
                P[..., k, :] += P[..., kp[k], :]
        return np.concatenate([P.reshape(f.shape[:-1] + (3 * nk,)), f[..., 3 * nk:]], axis=-1)

    def encode(self, frames):
        feats, anchor = super().encode(frames)
        return self._rel(feats), anchor

    def decode(self, features, anchor):
        return super().decode(self._abs(np.asarray(features, dtype=np.float64)), anchor)

    def mirror_features(self, features):
        return self._rel(super().mirror_features(self._abs(features)))


def use_parent_relative() -> None:
    """Patch ``ParentRelative`` in for ``local`` wherever the library builds it (this process)."""
    import motionzoo.data.representation as representation
    import motionzoo.data.sequence as sequence

    sequence.LocalRepresentation = ParentRelative
    plain = representation.make_representation

    def make(name, names, parents, up_axis="y"):
        rep = plain(name, names, parents, up_axis)
        return ParentRelative(**rep.get_config()) if name == "local" else rep

    representation.make_representation = make


def phase_takes(files: list[str], directory: Path, fps: float = 30.0) -> list[str]:
    """Every ``fps`` sampling of each take whose rate is a whole multiple of ``fps``, as BVH
    files in ``directory`` (``<folder>__<take>_p<k>.bvh``); other takes are kept as they are."""
    from motionzoo.bvh import Motion, read_bvh, write_bvh
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for f in map(Path, files):
        m = read_bvh(f)
        k = int(round(1.0 / (m.frame_time * fps)))
        if k < 2 or abs(k * m.frame_time * fps - 1.0) > 1e-3:
            out.append(str(f))
            continue
        for phase in range(k):
            target = directory / f"{f.parent.name}__{f.stem}_p{phase}.bvh"
            if not target.is_file():
                write_bvh(target, Motion(m.skeleton, m.channels[phase::k], m.frame_time * k))
            out.append(str(target))
    return out


def corpus(family: str, drop_fingers: bool = False, phases: Path | None = None) -> dict:
    """Training and test files and the loading options of a family (``phases``: the directory
    for every 30 fps sampling of the training takes, see ``--phases``)."""
    if family == "cmu":
        files = (sorted((DATA / "cmu_bvh11").glob("*.bvh")) + sorted((DATA / "cmu_fairmotion").glob("*.bvh"))
                 + sorted((DATA / "xia_deep_motion_editing").glob("*.bvh")))
        test = [str(f) for f in files if f.stem == "131_03"]
        train = [str(f) for f in files if f.stem != "131_03"]
        if phases is not None:
            train = phase_takes(train, phases)
        spec = {"train": train, "test": test, "cm_per_unit": CMU_CM_PER_UNIT, "joint_map": "auto",
                "joints": "shared", "by": "window", "val": 0.15, "eval_step": 5, "quality_seeds": 16}
        if drop_fingers:
            probe = MotionSequence(train, window=1, step=1000, normalize=False, shuffle=False, fps=30,
                                   joints="shared", joint_map="auto", verbose=False)
            spec["joints"] = [n for n in probe.joint_names if not any(k in n for k in FINGERS)]
        return spec
    if family in ("bandai", "bandai_small"):
        train, test = file_split(DATA / "bandai_namco_dataset1", 0.15, 0)
        if family == "bandai_small":
            cmu = MotionSequence(corpus("cmu")["train"], window=1, step=1000, normalize=False,
                                 shuffle=False, fps=30, joints="shared", joint_map="auto", verbose=False)
            target = sum(len(a) for a in cmu._store.arrays)
            lengths = {f: len(a) for f, a in zip(
                train, MotionSequence(train, window=1, step=1000, normalize=False, shuffle=False,
                                      verbose=False)._store.arrays)}
            chosen, total = [], 0
            for i in np.random.default_rng(0).permutation(len(train)):
                if total >= target:
                    break
                chosen.append(train[i])
                total += lengths[train[i]]
            train = sorted(chosen)
        # as benchmarks/quality.py and the shipped figures: seeds every 10 frames, 32 quality seeds
        return {"train": train, "test": test, "cm_per_unit": 1.0, "joint_map": None, "joints": None,
                "by": "file", "val": 0.1, "eval_step": 10, "quality_seeds": 32}
    raise ValueError(f"unknown family {family!r}: cmu, bandai_small or bandai")


def link_table(report, name: str, parents: np.ndarray, names: list[str], rest_cm: np.ndarray) -> list[dict]:
    """Per counted link: joint, depth from the root, rest length (cm), IJV (cm), sorted by depth."""
    depth = np.zeros(len(parents), dtype=int)
    for j, p in enumerate(parents):
        depth[j] = depth[p] + 1 if p >= 0 else 0
    rows = [{"joint": names[j], "depth": int(depth[j]), "rest_cm": float(rest_cm[j]),
             "ijv_cm": float(v)} for j, v in zip(report.joints, report.ijv_per_joint[name])]
    return sorted(rows, key=lambda r: (r["depth"], r["joint"]))


def draw_strip(tags: list[str], family: str, out: Path, png: Path, start: int = 100,
               drop_fingers: bool = False) -> None:
    """One row per run: the last seed frame and 5 of 400 generated frames from one held-out seed
    (``start``: the seed window's first frame in the first test take), front view, as PNG."""
    from motionzoo import plots
    spec = corpus(family, drop_fingers)
    test = MotionSequence(spec["test"][:1], window=WINDOW, step=5, normalize=False, shuffle=False,
                          cm_per_unit=spec["cm_per_unit"], fps=30, joints=spec["joints"],
                          joint_map=spec["joint_map"], verbose=False)
    seed = test._store.arrays[0][start:start + WINDOW][None]
    real = test._store.arrays[0][start:start + WINDOW + 400]
    rows = {"real": (real, test.skeleton, WINDOW)}
    for tag in tags:
        run = load_run(out / tag)
        frames = generate(run.model, seed, 400, parents=test.parents, verbose=0)[0]
        rows[tag] = (np.concatenate([seed[0], frames]), test.skeleton, WINDOW)
    plots.plot_pose_strip(rows, png, columns=6, fps=30)
    print(f"[rigs] {png}")


def spread(family: str) -> None:
    """Why bone error grows along the chain: per joint of the training data, the bone length, the
    spread (std, cm, mean over axes) of its ``local`` coordinates, which is the normaliser's
    scale for them, and the spread of its offset from its parent."""
    from motionzoo.data.representation import make_representation

    spec = corpus(family)
    ds = MotionSequence(spec["train"], window=1, step=1000, normalize=False, shuffle=False, fps=30,
                        joints=spec["joints"], joint_map=spec["joint_map"], verbose=False)
    X, cm = np.concatenate(ds._store.arrays), spec["cm_per_unit"]
    rep = make_representation("local", ds.joint_names, ds.parents)
    nk, kp = len(rep.kept), rep.kept_parents
    L = rep.encode(X)[0][:, :3 * nk].reshape(-1, nk, 3)
    rel = L - L[:, np.where(kp >= 0, kp, np.arange(nk))]
    std, rel_std = L.std(0).mean(-1) * cm, rel.std(0).mean(-1) * cm
    bone = np.linalg.norm(rel, axis=-1).mean(0) * cm
    print(f"{family}: {len(X)} training frames at 30 fps")
    print("| joint | links from the root | bone (cm) | spread of its local coordinates (cm) | "
          "spread of its offset from the parent (cm) |")
    print("|---|---:|---:|---:|---:|")
    depth = np.zeros(len(ds.parents), dtype=int)
    for j, p in enumerate(ds.parents):
        depth[j] = depth[p] + 1 if p >= 0 else 0
    for k, j in enumerate(rep.kept):
        if kp[k] >= 0:
            print(f"| {ds.joint_names[j]} | {depth[j]} | {bone[k]:.1f} | {std[k]:.1f} | {rel_std[k]:.1f} |")


def summary(out: Path) -> None:
    """One Markdown row per finished run in ``out``: the figures, IJV over the links with a
    non-zero rest length, and IJV by depth along the chain (1-3, 4-6, 7+ links from the root)."""
    print("| run | family | epochs | IJV_bones | IJV non-zero links | zero-length links | depth 1-3 | "
          "4-6 | 7+ | MID (data) | retention per 100-frame block | 10,000 frames: finite, retention "
          "per 1000 (min-max) |")
    print("|---" * 12 + "|")
    for path in sorted(out.glob("*/rigs*.json")):
        r = json.loads(path.read_text())
        label = f"{r['tag']} ({r.get('which', 'kept')} ep {r.get('epoch', '?')})"
        links = r["links"]

        def mean(rows):
            return f"{np.mean([x['ijv_cm'] for x in rows]):.2f}" if rows else "-"
        nonzero = [x for x in links if x["rest_cm"] > 0.5]
        zero = [x for x in links if x["rest_cm"] <= 0.5]
        by_depth = [mean([x for x in links if lo <= x["depth"] <= hi])
                    for lo, hi in ((1, 3), (4, 6), (7, 99))]
        long = r["long"]
        print(f"| {label} | {r['family']} | {r['epochs']} | {r['IJV_bones']:.2f} | {mean(nonzero)} | "
              f"{mean(zero)} ({len(zero)}) | {' | '.join(by_depth)} | {r['MID']:.1f} ({r['MID_data']:.1f}) | "
              f"{' '.join(f'{b:.2f}' for b in r['retention_blocks'])} | {long['finite']}, "
              f"{min(long['retention_per_1000']):.2f}-{max(long['retention_per_1000']):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--family", default="cmu", choices=("cmu", "bandai_small", "bandai"))
    ap.add_argument("--tag", required=True,
                    help="run name under --out ('summary': the table of all runs; 'spread': the data's "
                    "coordinate spread per joint)")
    ap.add_argument("--out", type=Path, default=Path("runs/rigs"))
    ap.add_argument("--epochs", type=int, default=80, help="epochs to train (candidates compare by epochs)")
    ap.add_argument("--seconds", type=float, default=1800.0, help="training time cap (a safety net)")
    ap.add_argument("--drop-fingers", action="store_true")
    ap.add_argument("--phases", action="store_true", help="cmu: train on every 30 fps sampling")
    ap.add_argument("--parent-relative", action="store_true", help="experiment: see the docstring")
    ap.add_argument("--n-seeds", type=int, default=128)
    ap.add_argument("--long-frames", type=int, default=10_000)
    ap.add_argument("--long-seeds", type=int, default=4)
    ap.add_argument("--reuse", action="store_true", help="evaluate the run already in OUT/TAG")
    ap.add_argument("--strip", type=Path, default=None,
                    help="only draw a pose strip PNG of the runs named by --tag (comma-separated)")
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    args = ap.parse_args()
    if args.tag == "summary":
        return summary(args.out)
    if args.tag == "spread":
        return spread(args.family)
    if args.strip is not None:
        return draw_strip(args.tag.split(","), args.family, args.out, args.strip,
                          drop_fingers=args.drop_fingers)
    import yaml

    over = {k: yaml.safe_load(v) for k, v in (o.split("=", 1) for o in args.overrides)}
    if args.phases and args.family != "cmu":
        ap.error("--phases is for --family cmu (the 120 fps takes)")
    spec = corpus(args.family, args.drop_fingers, args.out / "_phases" if args.phases else None)
    if args.parent_relative:
        use_parent_relative()
    run_dir = args.out / args.tag
    print(f"[rigs] {args.family}: {len(spec['train'])} training files, test {len(spec['test'])} "
          f"({', '.join(Path(f).stem for f in spec['test'][:4])}{' ...' if len(spec['test']) > 4 else ''}); "
          f"overrides {over}", flush=True)
    t = time.perf_counter()
    if args.reuse:
        run = load_run(run_dir)
    else:
        run = train_run(ENTRY, run_dir, data=spec["train"], epochs=args.epochs, patience=10_000,
                        overrides=over, seed=0, time_budget=args.seconds, val=spec["val"], test=0,
                        by=spec["by"], joints=spec["joints"], joint_map=spec["joint_map"],
                        quality_frames=200, quality_seeds=spec["quality_seeds"], verbose=2,
                        cm_per_unit=spec["cm_per_unit"], overwrite=True)
    train_s = time.perf_counter() - t
    if args.reuse and (run_dir / "rigs.json").is_file():       # the training time of the run itself
        train_s = json.loads((run_dir / "rigs.json").read_text())["train_seconds"]
    hist = (run_dir / "history.csv").read_text().strip().splitlines()
    epochs = len(hist) - 1

    test = MotionSequence(spec["test"], window=WINDOW, step=spec["eval_step"], normalize=False,
                          shuffle=False, cm_per_unit=spec["cm_per_unit"], fps=30, joints=spec["joints"],
                          joint_map=spec["joint_map"], verbose=False)
    kept_epoch = json.loads((run_dir / "state.json").read_text()).get("kept_epoch")
    common = {"family": args.family, "tag": args.tag, "overrides": over, "drop_fingers": args.drop_fingers,
              "phases": args.phases,
              "parent_relative": args.parent_relative, "train_files": len(spec["train"]),
              "train_seconds": train_s, "epochs": epochs}
    # the epoch the recipe keeps (monitor: val_retention_gap) and the last one
    for which, model, name in (("kept", run.model, "rigs.json"),
                               ("last", motionzoo.load(run_dir / "last.keras"), "rigs_last.json")):
        result = {**common, "which": which, "epoch": kept_epoch if which == "kept" else epochs,
                  **score(model, test, spec["cm_per_unit"], args)}
        (run_dir / name).write_text(json.dumps(result, indent=2))
        print(f"\n[rigs] {args.tag} ({which}: epoch {result['epoch']}): {epochs} epochs in {train_s:.0f} s; "
              f"{result['n_seeds']} seeds x 400 frames")
        print(f"  IJV_bones {result['IJV_bones']:.3f} cm | MID {result['MID']:.2f} cm "
              f"(data {result['MID_data']:.2f}) | energy/GT {result['energy_ratio']:.2f} | "
              f"err_400ms {result['err_400ms']:.2f} cm")
        print(f"  retention per 100-frame block: {' '.join(f'{b:.2f}' for b in result['retention_blocks'])}")
        long = result["long"]
        print(f"  {long['frames']} frames x {long['seeds']} seeds: finite {long['finite']}, "
              f"retention per 1000: {' '.join(f'{r:.2f}' for r in long['retention_per_1000'])}, "
              f"IJV_bones last 1000 {long['IJV_bones_last_1000']:.3f} cm")
        print("  per link (depth from root, rest cm, IJV cm):")
        for r in result["links"]:
            print(f"    {r['depth']:2d} {r['joint']:<18} {r['rest_cm']:6.2f} {r['ijv_cm']:6.3f}")


def score(model, test: MotionSequence, cm_per_unit: float, args) -> dict:
    """400 frames from the test seeds (the table's figures and the per-link IJV), then the long run."""
    report = evaluate_models({ENTRY: model}, test, n_frames=400, truth_frames=TRUTH,
                             n_seeds=args.n_seeds, mode="stateful", verbose=0)
    row, gt = report.table[ENTRY], report.table[GROUND_TRUTH]
    blocks = np.atleast_1d(report.retention_per_block[ENTRY])
    parents = np.asarray(test.parents)
    links = link_table(report, ENTRY, parents, list(test.joint_names), metrics_rest_cm(test, cm_per_unit))
    seed, _ = test.seeds(args.long_seeds, TRUTH)
    frames = generate(model, seed, args.long_frames, parents=test.parents, verbose=0)
    ref = report.settings["reference_step"] / cm_per_unit
    per_1000 = [float(metrics.mean_step(frames[:, max(0, i - 1):i + 1000]) / ref)
                for i in range(0, args.long_frames, 1000)]
    per_link = metrics.ijv(frames[:, -1000:], parents, seed[:, 0], per_joint=True, scale=cm_per_unit)
    counted = np.searchsorted(np.flatnonzero(parents >= 0), report.joints)   # columns: joints with a parent
    return {
        "joints": len(test.joint_names), "n_seeds": report.settings["n_seeds"],
        "IJV_bones": row["IJV_bones"], "MID": row["MID_avg"], "MID_data": gt["MID_avg"],
        "energy_ratio": row["Energy_avg"] / gt["Energy_avg"], "err_400ms": row.get("err_400ms"),
        "retention_blocks": blocks.tolist(), "links": links,
        "long": {"frames": args.long_frames, "seeds": int(seed.shape[0]),
                 "finite": bool(np.isfinite(frames).all()), "retention_per_1000": per_1000,
                 "IJV_bones_last_1000": float(np.mean(per_link[..., counted]))},
    }


def metrics_rest_cm(ds: MotionSequence, cm_per_unit: float) -> np.ndarray:
    """(J,) each joint's link length to its parent in cm, at the data's first frame."""
    from motionzoo.bones import link_lengths

    return link_lengths(ds._store.arrays[0][:1], np.asarray(ds.parents))[0] * cm_per_unit


if __name__ == "__main__":
    main()
