"""Joint-name maps: rename each file's joints onto one canonical set, so mixed sources merge.

Exporters name the same joints differently: CMU's 3ds-Max conversion calls the thigh
``LeftHip`` and the upper arm ``LeftShoulder``, its MotionBuilder conversion ``LeftUpLeg`` and
``LeftArm`` (its ``LeftShoulder`` is the clavicle); Mixamo prefixes every name with
``mixamorig:``; Bandai-Namco writes ``UpperLeg_L``, Unreal Engine's mannequins ``thigh_l``.
With ``joints="shared"`` alone, such a mix keeps only the few names that happen to agree (Hips,
Neck, Head). A joint map renames every file's joints first:

- a built-in map by name: ``"auto"`` (per file, the first naming family that fits, see
  :func:`builtin_joint_maps`), or one family: ``"bandai_namco"``, ``"cmu"`` (both CMU naming
  variants), ``"lafan1"``, ``"mixamo"``, ``"unreal"`` (UE4's and UE5's mannequins). They rename
  onto the Mixamo / MotionBuilder names without prefix (:func:`canonical_joint_names`); the maps
  are data, in ``joint_maps.yaml`` beside this module;
- a mapping ``{name in the file: new name}`` (a dict, or a YAML/JSON file of one): joints it
  does not name keep theirs.

Example:
    >>> jm = resolve_joint_map("auto")
    >>> jm.rename(["Hips", "LHipJoint", "LeftHip", "LeftKnee", "LeftCollar", "LeftShoulder"])[0]
    ['Hips', 'LeftHipJoint', 'LeftUpLeg', 'LeftLeg', 'LeftShoulder', 'LeftArm']
    >>> resolve_joint_map({"Pelvis": "Hips"}).rename(["Pelvis", "Chest"])[0]
    ['Hips', 'Chest']
"""
from __future__ import annotations

import functools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

#: the built-in maps' data (package data)
BUILTIN_FILE = Path(__file__).with_name("joint_maps.yaml")
#: the built-in map that picks a naming family per file
AUTO = "auto"
#: the naming families the built-in maps know, as messages name them
KNOWN_FAMILIES = "CMU, Mixamo, Bandai-Namco, LAFAN1, Unreal Engine"


class JointMapError(ValueError):
    """A joint map that cannot be read or applied; the message names the map and the key."""


@dataclass(frozen=True)
class _Variant:
    name: str
    names: dict[str, str]
    detect: frozenset[str] = frozenset()
    strip_prefix: re.Pattern | None = None
    detect_prefix: bool = False

    def stripped(self, names: Sequence[str]) -> list[str]:
        if self.strip_prefix is None:
            return list(names)
        return [self.strip_prefix.sub("", n, count=1) for n in names]

    def applies(self, names: Sequence[str]) -> bool:
        if self.detect_prefix and self.strip_prefix is not None:
            return any(self.strip_prefix.match(n) for n in names)
        return not self.detect.isdisjoint(self.stripped(names))


@dataclass(frozen=True)
class JointMap:
    """A resolved joint map (see :func:`resolve_joint_map`).

    Attributes:
        label: what it is called in messages: the built-in name, the file, or ``"joint_map"``.
        config: what a run records to rebuild it: the built-in name, or the ``{old: new}`` dict.
    """

    label: str
    config: Any
    variants: tuple[_Variant, ...] = field(repr=False, default=())

    def rename(self, names: Sequence[str], where: str = "") -> tuple[list[str], str | None]:
        """``names`` renamed by the first variant that applies; and that variant's name.

        Args:
            names: one skeleton's joint names, in file order.
            where: the file (or array) they come from, for the error message.

        Returns:
            ``(new_names, variant)``: ``variant`` is None (and the names unchanged) when no
            variant of the map recognises the names.

        Raises:
            JointMapError: two joints would get the same name.
        """
        names = [str(n) for n in names]
        for variant in self.variants:
            if not variant.applies(names):
                continue
            new = [variant.names.get(n, n) for n in variant.stripped(names)]
            seen: dict[str, str] = {}
            for old, n in zip(names, new):
                if n in seen:
                    raise JointMapError(
                        f"{where or 'skeleton'}: joint map {self.label} gives joints {seen[n]!r} and "
                        f"{old!r} the same name {n!r}; map one of them to another name")
                seen[n] = old
            return new, variant.name
        return names, None

    def apply(self, skeleton: Any, where: str = "") -> tuple[Any, str | None]:
        """``skeleton`` with renamed joints (the same object when nothing changes); and the
        variant applied (None when the map does not recognise it)."""
        new, variant = self.rename(skeleton.names, where)
        if new == list(skeleton.names):
            return skeleton, variant
        return rename_skeleton(skeleton, new), variant


def rename_skeleton(skeleton: Any, names: Sequence[str]) -> Any:
    """A copy of ``skeleton`` with new joint names (same hierarchy, offsets and channels).

    Example:
        >>> from motionzoo.bvh.skeleton import Skeleton
        >>> sk = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]], [("Xrotation",)] * 2)
        >>> rename_skeleton(sk, ["Hips", "Spine"]).names
        ['Hips', 'Spine']
    """
    from motionzoo.bvh.skeleton import Skeleton

    if len(names) != len(skeleton.names):
        raise ValueError(f"rename_skeleton: {len(names)} names for {len(skeleton.names)} joints")
    return Skeleton(list(names), skeleton.parents.copy(), skeleton.offsets.copy(),
                    list(skeleton.channels), {j: o.copy() for j, o in skeleton.end_sites.items()})


# ------------------------------------------------------------------ built-in maps
def _builtin_error(where: str, what: str) -> JointMapError:
    return JointMapError(f"{BUILTIN_FILE}: {where}: {what} (the package's joint maps are broken; "
                         f"reinstall motionzoo)")


@functools.lru_cache(maxsize=1)
def _builtin() -> tuple[dict[str, tuple[_Variant, ...]], tuple[str, ...]]:
    from motionzoo._io import load_yaml

    data = load_yaml(BUILTIN_FILE.read_text(encoding="utf-8"))
    families: dict[str, tuple[_Variant, ...]] = {}
    for family, variants in (data.get("families") or {}).items():
        out = []
        for i, v in enumerate(variants):
            where = f"families.{family}[{i}]"
            names = _check_names(v.get("names") or {}, lambda key: _builtin_error(where, key))
            prefix = v.get("strip_prefix")
            out.append(_Variant(str(v.get("variant", family)), names,
                                frozenset(str(n) for n in v.get("detect") or ()),
                                re.compile(prefix) if prefix else None, bool(v.get("detect_prefix"))))
        families[str(family)] = tuple(out)
    return families, tuple(str(n) for n in data.get("canonical") or ())


def builtin_joint_maps() -> list[str]:
    """Names ``joint_map=`` takes for a built-in map: ``"auto"`` first, then the families.

    Example:
        >>> builtin_joint_maps()
        ['auto', 'mixamo', 'bandai_namco', 'cmu', 'lafan1', 'unreal']
    """
    return [AUTO, *_builtin()[0]]


def canonical_joint_names() -> list[str]:
    """The names the built-in maps rename onto (Mixamo's without prefix, plus CMU's extras).

    Example:
        >>> canonical_joint_names()[:6]
        ['Root', 'Hips', 'LowerBack', 'Spine', 'Spine1', 'Spine2']
    """
    return list(_builtin()[1])


# ------------------------------------------------------------------ user maps
def _user_variant(label: str, names: dict[str, str]) -> _Variant:
    # applies to a file holding one of its names (the others get a warning from load_source)
    return _Variant(label, names, frozenset(names))


def _check_names(mapping: Any, error: Any, user: bool = False) -> dict[str, str]:
    """``mapping`` as ``{str: str}``; ``error(text)`` builds the exception for a bad entry."""
    if not isinstance(mapping, Mapping):
        raise error(f"expected a mapping of joint names (old name: new name), found "
                    f"{type(mapping).__name__}")
    if user and not mapping:
        raise error("the mapping is empty; expected 'old name: new name' entries")
    out: dict[str, str] = {}
    for key, value in mapping.items():
        if not isinstance(key, str) or not key.strip():
            raise error(f"key {key!r}: expected a joint name (a non-empty string), found "
                        f"{type(key).__name__} {key!r}")
        if not isinstance(value, str) or not value.strip():
            found = "nothing" if value is None else f"{type(value).__name__} {value!r}"
            raise error(f"key {key!r}: expected the new joint name (a non-empty string), "
                        f"found {found}")
        out[key] = value
    return out


def _read_file(path: Path) -> dict[str, str]:
    from motionzoo._io import load_yaml, yaml_error_summary

    def error(what: str) -> JointMapError:
        return JointMapError(f"joint map {path}: {what}")

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"cannot read it ({err.__class__.__name__}: {err})") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise error(f"line {err.lineno}, column {err.colno}: {err.msg}") from None
    else:
        import yaml

        try:
            data = load_yaml(text)
        except yaml.YAMLError as err:
            raise error(yaml_error_summary(err)) from None
    if data is None:
        raise error("the file is empty; expected a mapping of joint names (old name: new name)")
    return _check_names(data, error, user=True)


def resolve_joint_map(spec: Any) -> JointMap | None:
    """A :class:`JointMap` from what ``joint_map=`` accepts.

    Args:
        spec: None (no renaming); a built-in map's name (:func:`builtin_joint_maps`); the path
            of a YAML or JSON file holding ``{old name: new name}``; such a mapping itself;
            or a JointMap.

    Returns:
        The JointMap, or None for None.

    Raises:
        JointMapError: an unknown name, a file that does not exist or does not parse, or an
            entry that is not a pair of joint names (the message names the file and the key).

    Example:
        >>> resolve_joint_map("cmu").label
        'cmu'
    """
    if spec is None or isinstance(spec, JointMap):
        return spec
    if isinstance(spec, Mapping):
        names = _check_names(spec, lambda what: JointMapError(f"joint_map: {what}"), user=True)
        return JointMap("joint_map", dict(names), (_user_variant("joint_map", names),))
    if isinstance(spec, (str, os.PathLike)):
        text = str(spec)
        families = _builtin()[0]
        if text == AUTO:
            return JointMap(AUTO, AUTO, tuple(v for vs in families.values() for v in vs))
        if text in families:
            return JointMap(text, text, families[text])
        path = Path(text)
        if path.suffix.lower() in (".yaml", ".yml", ".json") or path.exists():
            if not path.is_file():
                raise JointMapError(f"joint map {path}: the file does not exist")
            names = _read_file(path)
            return JointMap(str(path), dict(names), (_user_variant(str(path), names),))
        raise JointMapError(f"unknown joint map {text!r}: expected one of "
                            f"{', '.join(builtin_joint_maps())}, or a YAML file of "
                            f"'old name: new name' lines")
    raise JointMapError(f"joint_map must be a built-in map's name, a YAML file or a mapping of "
                        f"joint names; got {type(spec).__name__}")


def map_onto(names: Sequence[str], target: Sequence[str]) -> dict[str, str] | None:
    """A map ``{name: target name}`` that renames joints of one naming family onto another's
    (CMU's MotionBuilder names onto a model trained on its 3ds-Max names), through the known
    families' names (``"auto"``); None when it does not give every name of ``target``.

    Args:
        names: the joints to rename (a seed's or a file's, in file order).
        target: the joint names wanted (a model's).

    Example:
        >>> map_onto(["Hips", "LeftUpLeg", "LeftLeg"], ["Hips", "LeftHip", "LeftKnee"])
        {'Hips': 'Hips', 'LeftUpLeg': 'LeftHip', 'LeftLeg': 'LeftKnee'}
        >>> map_onto(["Hips", "Spine"], ["Hips", "LeftHip"]) is None
        True
    """
    auto = resolve_joint_map(AUTO)
    try:
        ours, _ = auto.rename(names)
        theirs, _ = auto.rename(target)
    except JointMapError:
        return None
    back = dict(zip(theirs, target))
    if len(back) < len(target) or not set(back) <= set(ours):
        return None
    return {old: back[new] for old, new in zip(names, ours) if new in back}


def map_to(names: Sequence[str], target: Sequence[str]) -> Any:
    """The map that gives joints ``names`` every name of ``target`` (a model's): ``"auto"``
    where the known families' names are the target's, else a :func:`map_onto` dict (one
    family's names onto another's); None where neither does.

    Example:
        >>> map_to(["Hips", "LeftHip", "LeftKnee"], ["Hips", "LeftUpLeg", "LeftLeg"])
        'auto'
        >>> map_to(["Hips", "LeftUpLeg", "LeftLeg"], ["Hips", "LeftHip", "LeftKnee"])
        {'Hips': 'Hips', 'LeftUpLeg': 'LeftHip', 'LeftLeg': 'LeftKnee'}
    """
    try:
        renamed, _ = resolve_joint_map(AUTO).rename(names)
    except JointMapError:
        return None
    if set(target) <= set(renamed):
        return AUTO
    return map_onto(names, target)


def map_motion(motion: Any, joint_map: Any, where: str = "") -> Any:
    """A :class:`motionzoo.Motion` whose skeleton has the joint names ``joint_map`` gives
    (the same channels; ``motion`` itself when nothing changes), e.g. a seed for a model
    trained with that map.

    Example:
        >>> seed = map_motion(read_bvh("walk.bvh"), "auto", "walk.bvh")   # doctest: +SKIP
    """
    from motionzoo.bvh.motion import Motion

    resolved = resolve_joint_map(joint_map)
    if resolved is None:
        return motion
    skeleton, _ = resolved.apply(motion.skeleton, where)
    if skeleton is motion.skeleton:
        return motion
    return Motion(skeleton, motion.channels, motion.frame_time,
                  position_channels=motion.position_channels)
