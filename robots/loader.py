"""Load and validate robot YAML files into :class:`robots.description.Robot`.

Every problem of a file is collected and reported at once, each naming the file, its line,
the joint (or section) and the field, e.g. ``hexapod.yaml: line 9: joint P2.lift: id: 300 is
outside 0..252``. A misspelled key is reported with the closest known one and does not drop
its joint (no cascade of false structure errors); duplicate keys and tabs are problems too.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import MISSING, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from gaitrun.driver.models import MODELS
from gaitrun.errors import ArgumentError, GaitError, GaitrunError, suggest
from gaitrun.robots import calibration as calibration_file
from gaitrun.robots.description import (
    CHAIN_JOINTS,
    LEG_JOINTS,
    BodyMode,
    BusSettings,
    GaitDefaults,
    Geometry,
    Ground,
    GroundModel,
    Joint,
    JointKind,
    Robot,
    Tracking,
    check_hildebrand,
    limits_off_scale,
    parse_joint_name,
)

# How the weight is shared among the stance contacts (gaits/mechanics/ground.py normal_loads).
NORMAL_LOADS = ("balance", "equal")
AXES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

_JOINT_KEYS = {"name", "id", "model", "zero_offset_deg", "direction", "limits_deg"}
_TOP_KEYS = {"name", "description", "bus", "joints", "geometry", "ground", "gait", "tracking", "calibration",
             "robot_id"}
_ROBOT_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")  # part of a file name: no spaces, no slashes


def robot_id_problem(value: Any) -> str | None:
    """What is wrong with a robot id (the file's ``robot_id:``, ``--robot-id``), or None."""
    if isinstance(value, bool) or not isinstance(value, (str, int)) or not _ROBOT_ID.match(str(value)):
        return (f"expected a short name for this physical robot (letters, digits, '.', '_', '-'; "
                f"e.g. lab2), got {value!r}")
    return None


class _Mapping(dict):
    """A YAML mapping that remembers its line and each key's line (1-based)."""

    line: int = 0
    key_lines: dict


class _Sequence(list):
    """A YAML sequence that remembers its line (1-based)."""

    line: int = 0


class _YamlLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """SafeLoader that also reads ``1e-3`` and ``2.0e5`` as numbers (YAML 1.2 floats), keeps
    the line of every mapping, key and list, and records duplicate keys (``duplicates``:
    (line, key, first line)) instead of silently keeping the last value. On libyaml's parser
    where PyYAML has it (its wheels do): 1.5 ms for the myriapod's file instead of 15."""

    def __init__(self, stream):
        super().__init__(stream)
        self.duplicates: list[tuple[int, str, int]] = []

    def construct_mapping(self, node, deep=False):
        self.flatten_mapping(node)
        out = _Mapping()
        out.line, out.key_lines = node.start_mark.line + 1, {}
        for key_node, value_node in node.value:
            key = self.construct_object(key_node, deep=deep)
            line = key_node.start_mark.line + 1
            if key in out.key_lines:
                self.duplicates.append((line, str(key), out.key_lines[key]))
                continue
            out[key] = self.construct_object(value_node, deep=deep)
            out.key_lines[key] = line
        return out

    def construct_sequence(self, node, deep=False):
        out = _Sequence(self.construct_object(child, deep=deep) for child in node.value)
        out.line = node.start_mark.line + 1
        return out


_YamlLoader.add_constructor("tag:yaml.org,2002:map", lambda loader, node: loader.construct_mapping(node, deep=True))
_YamlLoader.add_constructor("tag:yaml.org,2002:seq", lambda loader, node: loader.construct_sequence(node, deep=True))


_YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9_]+|[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?$
                |^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$""", re.X),
    list("-+0123456789."),
)


class UnknownRobot(ArgumentError):
    """A robot argument that is neither a shipped robot's name nor a path (exit 2, a bad argument)."""


class RobotFileError(GaitrunError):
    """A robot file that cannot be used; ``problems`` lists every located problem."""

    def __init__(self, path: Path | str, problems: list[str]):
        self.path = Path(path)
        self.problems = list(problems)
        head = f"{self.path}: {len(self.problems)} problem{'s' if len(self.problems) != 1 else ''}"
        super().__init__(head + "".join(f"\n  {p}" for p in self.problems))


def robots_dir() -> Path:
    """Folder of the shipped robot files (package data of ``robots``, installed beside this module;
    ``importlib.resources`` would load zipfile for it: ~10 ms of every command's start-up)."""
    return Path(__file__).resolve().parent


def list_robots() -> list[str]:
    return sorted(p.stem for p in robots_dir().glob("*.yaml"))


def is_path(text: str) -> bool:
    """A robot argument names a file when it contains ``/`` or ends in ``.yaml``/``.yml``;
    anything else is a shipped robot's name (so ``hexapod`` is never a folder of that name)."""
    return "/" in text or text.lower().endswith((".yaml", ".yml"))


def resolve(name_or_path: str | Path) -> Path:
    """A shipped robot name (``hexapod``, any case) or a path to a YAML file."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or is_path(text):
        candidate = Path(text).expanduser()
        if candidate.is_dir():
            raise RobotFileError(candidate, ["is a folder, not a robot file (`gaitrun check DIR` checks every "
                                             "YAML file in a folder)"])
        if not candidate.is_file():
            raise RobotFileError(candidate, ["file not found"])
        return candidate
    shipped = {name.lower(): name for name in list_robots()}
    if text.lower() in shipped:
        return robots_dir() / f"{shipped[text.lower()]}.yaml"
    local = Path(text)
    hint = suggest(text, shipped.values()) or (f" (for the file here, write ./{text})" if local.is_file() else "")
    raise UnknownRobot(f"unknown robot {text!r}{hint}: not one of {', '.join(list_robots())}, "
                       "and not a path (a path contains / or ends in .yaml)")


def load_robot(name_or_path: str | Path, calibration: str | Path | None = None, *,
               calibrated: bool = True, robot_id: str | None = None) -> Robot:
    """Load, validate and freeze a robot description, with its calibration file overlaid
    (``calibration``, else the file's ``calibration:`` key, else the per-user default of its
    :attr:`~Robot.state_name`; see :mod:`robots.calibration`). An explicit ``calibration`` must
    exist; ``calibrated=False`` gives the file's own offsets. ``robot_id`` (``--robot-id``)
    replaces the file's ``robot_id:``."""
    robot = _load_file(name_or_path)
    if robot_id is not None:
        problem = robot_id_problem(robot_id)
        if problem:
            raise GaitrunError(f"--robot-id: {problem}")
        robot = replace(robot, robot_id=str(robot_id))
    if not calibrated:
        return robot
    path, explicit = calibration_file.locate(robot, robot.calibration_key, calibration)
    if path.is_file():
        return calibration_file.overlay(robot, path)
    if explicit:
        raise calibration_file.CalibrationError(f"calibration {path}: no such file (write it with `gaitrun calibrate`)")
    return robot


def _load_file(name_or_path: str | Path) -> Robot:
    path = resolve(name_or_path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobotFileError(path, [f"byte {exc.start}: not UTF-8 text (is it a YAML file?)"]) from None
    tabs = [f"line {n}: a tab in the indentation: use spaces" for n, row in enumerate(text.splitlines(), 1)
            if "\t" in row[: len(row) - len(row.lstrip(" \t"))]]
    loader = _YamlLoader(text)
    try:
        data = loader.get_single_data()
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        loc = f"line {where.line + 1}: " if where is not None else ""
        raise RobotFileError(path, tabs or [f"{loc}not valid YAML ({getattr(exc, 'problem', exc)})"]) from None
    finally:
        loader.dispose()
    builder = _Builder(path, hashlib.sha256(raw).hexdigest(), data)
    builder.problems += tabs + [f"line {line}: {key}: duplicate key (first on line {first})"
                                for line, key, first in loader.duplicates]
    return builder.build(data)


class _Builder:
    def __init__(self, path: Path, sha256: str, data: Any = None):
        self.path = path
        self.sha256 = sha256
        self.problems: list[str] = []
        self.data = data if isinstance(data, dict) else {}
        self.joint_items: dict[str, Any] = {}  # 'joint P2.lift' / 'joint #3' -> its mapping
        self.dropped = 0  # joints left out for their own problems (structure is then not judged)

    def problem(self, where: str, msg: str) -> None:
        line = self.line(where, msg)
        self.problems.append(f"{f'line {line}: ' if line else ''}{where}: {msg}")

    def line(self, where: str, msg: str) -> int | None:
        """The line a problem is on: the key named by ``where`` (``geometry.mass_kg``), or the
        field a joint's message starts with (``id: ...``), else its mapping's or section's line."""
        if where.startswith("joint"):
            item = self.joint_items.get(where)
            if item is None:  # a leg named in a structure problem: its section
                return _key_line(self.data, "joints") or getattr(self.data, "line", None)
            field = msg.split(":", 1)[0]
            return getattr(item, "key_lines", {}).get(field) or getattr(item, "line", None)
        node, line = self.data, getattr(self.data, "line", None)  # a missing key: its enclosing mapping
        for part in where.split("."):
            if not isinstance(node, dict) or part not in node:
                break
            line = _key_line(node, part) or line
            node = node[part]
        return line

    def unknown_key(self, where: str, key: Any, known) -> None:
        known = list(known)
        self.problem(where, f"unknown key{suggest(str(key), known)} (known: {', '.join(known)})")

    # -- generic section handling -------------------------------------------------------
    def section(self, data: dict, key: str, cls: type, where: str, required: bool = True) -> Any:
        """Build dataclass ``cls`` from mapping ``data[key]``: unknown, missing, mistyped keys."""
        sub = data.get(key)
        if sub is None:
            if required:
                self.problem(where, "missing required section")
                return None
            sub = {}
        if not isinstance(sub, dict):
            self.problem(where, f"expected a mapping, got {type(sub).__name__}")
            return None
        spec = {f.name: f for f in fields(cls)}
        for k in sub:
            if k not in spec:
                self.unknown_key(f"{where}.{k}", k, spec)
        kwargs: dict[str, Any] = {}
        complete = True
        for name, f in spec.items():
            if name not in sub:
                if f.default is MISSING and f.default_factory is MISSING:
                    self.problem(f"{where}.{name}", "missing required key")
                    complete = False
                continue
            value = sub[name]
            if not self.check_type(f"{where}.{name}", value, f.type):
                complete = False
                continue
            kwargs[name] = float(value) if _is_float_type(f.type) and value is not None else value
        return cls(**kwargs) if complete else None

    def check_type(self, where: str, value: Any, annotation: str) -> bool:
        ann = str(annotation)
        if value is None:
            if "None" in ann:
                return True
            self.problem(where, "must not be empty")
            return False
        if _is_float_type(ann):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.problem(where, f"expected a number, got {value!r}")
                return False
            return True
        if ann.startswith("int"):
            if isinstance(value, bool) or not isinstance(value, int):
                self.problem(where, f"expected an integer, got {value!r}")
                return False
            return True
        if ann.startswith("str"):
            if not isinstance(value, str):
                self.problem(where, f"expected text, got {value!r}")
                return False
            return True
        return True

    # -- the file ------------------------------------------------------------------------
    def build(self, data: Any) -> Robot:
        if not isinstance(data, dict):
            raise RobotFileError(self.path, ["top level: expected a mapping of sections"])
        for k in data:
            if k not in _TOP_KEYS:
                self.unknown_key(str(k), k, sorted(_TOP_KEYS))
        name = data.get("name", self.path.stem)
        if not isinstance(name, str) or not name:
            self.problem("name", f"expected text, got {name!r}")
            name = self.path.stem
        description = data.get("description", "")
        calibration = data.get("calibration")
        if calibration is not None and not isinstance(calibration, str):
            self.problem("calibration", f"expected a file path, got {calibration!r}")
            calibration = None
        robot_id = data.get("robot_id")
        if robot_id is not None and robot_id_problem(robot_id):
            self.problem("robot_id", robot_id_problem(robot_id))
            robot_id = None
        bus = self.section(data, "bus", BusSettings, "bus", required=False)
        geometry = self.section(data, "geometry", Geometry, "geometry")
        gait = self.section(data, "gait", GaitDefaults, "gait")
        tracking = self.section(data, "tracking", Tracking, "tracking", required=False)
        ground = self.ground(data.get("ground"))
        joints = self.joints(data.get("joints"))
        structure = self.structure(joints) if joints and not self.dropped else None
        self.check_values(geometry, gait, tracking, bus)
        if self.problems or structure is None:
            if not self.problems:
                self.problem("joints", "no joints")
            raise RobotFileError(self.path, self.problems)
        kind, pairs, coupled, modules = structure
        gait = replace(gait, body_mode=BodyMode(gait.body_mode))
        return Robot(
            name=name, path=self.path.resolve(), sha256=self.sha256, description=str(description or ""),
            kind=kind, pairs=pairs, coupled=coupled, modules=modules, bus=bus, joints=tuple(joints),
            geometry=geometry, ground=ground, gait=gait, tracking=tracking, calibration_key=calibration,
            robot_id=None if robot_id is None else str(robot_id),
        )

    def ground(self, sub: Any) -> Ground | None:
        if sub is None:
            self.problem("ground", "missing required section")
            return None
        if not isinstance(sub, dict):
            self.problem("ground", "expected a mapping with 'model' and 'params'")
            return None
        for k in sub:
            if k not in ("model", "params", "normal_loads"):
                self.unknown_key(f"ground.{k}", k, ("model", "params", "normal_loads"))
        loads = sub.get("normal_loads", "balance")
        if loads not in NORMAL_LOADS:
            self.problem("ground.normal_loads", f"expected one of {', '.join(NORMAL_LOADS)}, got {loads!r}"
                         + suggest(str(loads), NORMAL_LOADS))
            loads = "balance"
        model = sub.get("model")
        if model not in GroundModel.names():
            self.problem("ground.model", f"unknown ground model {model!r}{suggest(str(model), GroundModel.names())} "
                                         f"(known: {', '.join(GroundModel.names())})")
            return None
        model = GroundModel(model)
        params = sub.get("params") or {}
        if not isinstance(params, dict):
            self.problem("ground.params", "expected a mapping of numbers")
            return None
        need = model.params
        known = need + tuple(model.optional)
        for k, v in params.items():
            if k not in known:
                self.problem(f"ground.params.{k}", f"unknown parameter for {model}{suggest(str(k), known)} "
                                                   f"(known: {', '.join(known)})")
            elif isinstance(v, bool) or not isinstance(v, (int, float)):
                self.problem(f"ground.params.{k}", f"expected a number, got {v!r}")
            elif v < 0 and k not in model.signed:
                self.problem(f"ground.params.{k}", f"expected a non-negative number, got {v!r}")
            elif k == "belly_load_fraction" and v >= 1:
                self.problem(f"ground.params.{k}", f"expected a fraction of the weight below 1, got {v!r}")
        for k in need:
            if k not in params:
                self.problem(f"ground.params.{k}", f"missing required parameter for {model}")
        return Ground(model=model, params=MappingProxyType(dict(model.optional) | {
            k: float(v) for k, v in params.items() if k in known and isinstance(v, (int, float))}), normal_loads=loads)

    def joints(self, items: Any) -> list[Joint]:
        if items is None:
            self.problem("joints", "missing required section")
            return []
        if not isinstance(items, list):
            self.problem("joints", "expected a list of joints")
            return []
        out: list[Joint] = []
        ids: dict[int, str] = {}
        names: set[str] = set()
        for n, item in enumerate(items, 1):
            if not isinstance(item, dict):
                self.problem(f"joint #{n}", "expected a mapping")
                continue
            name = item.get("name")
            where = f"joint {name}" if isinstance(name, str) else f"joint #{n}"
            self.joint_items.setdefault(where, item)
            joint = self.joint(item, where)
            if joint is None:
                self.dropped += 1
                continue
            if joint.name in names:
                self.problem(where, "name: duplicate joint name")
            names.add(joint.name)
            if joint.id in ids:
                self.problem(where, f"id: duplicate servo ID {joint.id} (also {ids[joint.id]})")
            ids[joint.id] = joint.name
            out.append(joint)
        return out

    def joint(self, item: dict, where: str) -> Joint | None:
        for k in item:  # reported, but the joint is still built (no cascade of false structure errors)
            if k not in _JOINT_KEYS:
                known = sorted(_JOINT_KEYS)
                self.problem(where, f"{k}: unknown key{suggest(str(k), known)} (known: {', '.join(known)})")
        before = len(self.problems)
        for k in _JOINT_KEYS - {"zero_offset_deg", "direction"}:
            if k not in item:
                self.problem(where, f"{k}: missing required key")
        name = item.get("name")
        parsed = parse_joint_name(name) if isinstance(name, str) else None
        if name is not None and parsed is None:
            self.problem(where, f"name: {name!r} is not a joint name (L1.lift, R2.shoulder, P1.lift, body1, "
                                "lateral1, vertical1, ...)")
        model = MODELS.get(item.get("model")) if isinstance(item.get("model"), str) else None
        if "model" in item and model is None:
            self.problem(where, f"model: unknown servo model {item['model']!r}{suggest(str(item['model']), MODELS)} "
                                f"(known: {', '.join(MODELS)})")
        sid = item.get("id")
        if "id" in item:
            if isinstance(sid, bool) or not isinstance(sid, int):
                self.problem(where, f"id: expected an integer, got {sid!r}")
            elif model is not None and not 0 <= sid <= model.max_id:
                self.problem(where, f"id: {sid} is outside 0..{model.max_id} for {model.name}")
        offset = item.get("zero_offset_deg", 0.0)
        if isinstance(offset, bool) or not isinstance(offset, (int, float)):
            self.problem(where, f"zero_offset_deg: expected a number, got {offset!r}")
            offset = 0.0
        direction = item.get("direction", 1)
        if direction not in (1, -1) or isinstance(direction, bool):
            self.problem(where, f"direction: expected 1 or -1, got {direction!r}")
            direction = 1
        limits = item.get("limits_deg")
        if "limits_deg" in item:
            if (not isinstance(limits, list) or len(limits) != 2
                    or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in limits)):
                self.problem(where, f"limits_deg: expected [low, high] in degrees, got {limits!r}")
                limits = None
            elif not limits[0] < limits[1]:
                self.problem(where, f"limits_deg: low {limits[0]} must be below high {limits[1]}")
                limits = None
            elif model is not None:
                half = model.range_deg / 2
                if limits[1] - limits[0] > model.range_deg or max(abs(limits[0]), abs(limits[1])) > half:
                    self.problem(where, f"limits_deg: {limits} exceeds the servo's {model.range_deg:g} deg "
                                        f"range (-{half:g}..{half:g})")
                else:
                    off_scale = limits_off_scale(model, offset, direction, limits)
                    if off_scale:
                        self.problem(where, f"limits_deg: {off_scale}")
        if len(self.problems) > before or parsed is None or model is None:
            return None
        kind, index, side = parsed.kind, parsed.index, parsed.side
        if index < 1:
            self.problem(where, "name: numbering starts at 1")
            return None
        return Joint(name=name, id=sid, servo=model, zero_offset_deg=float(offset), direction=int(direction),
                     limits_deg=(float(limits[0]), float(limits[1])), kind=kind, index=index, side=side)

    def structure(self, joints: list[Joint]) -> tuple[str, int, bool, int] | None:
        """Check the joint set is a robot this project knows; return (kind, pairs, coupled, modules)."""
        by = {(j.kind, j.index, j.side) for j in joints}
        legs = [j for j in joints if j.kind in LEG_JOINTS]
        chain = {k: sorted(j.index for j in joints if j.kind is k) for k in CHAIN_JOINTS}
        lateral, vertical = chain[JointKind.LATERAL], chain[JointKind.VERTICAL]
        if lateral or vertical:
            if legs or chain[JointKind.BODY]:
                self.problem("joints", "a sidewinder (lateral/vertical joints) cannot also have legs or body joints")
                return None
            m = max(lateral + vertical)
            for k in (JointKind.LATERAL, JointKind.VERTICAL):
                missing = sorted(set(range(1, m + 1)) - set(chain[k]))
                if missing:
                    self.problem("joints", f"sidewinder modules 1..{m} need {k}{{i}}; missing "
                                           + ", ".join(f"{k}{i}" for i in missing))
            return ("sidewinder", 0, False, m) if not self.problems else None
        if not legs:
            self.problem("joints", "no leg joints (L1.lift, L1.shoulder, ... or P1.lift, ...)")
            return None
        sides = {j.side for j in legs}
        coupled = "P" in sides
        if coupled and sides != {"P"}:
            self.problem("joints", "coupled pairs (P1.lift, ...) cannot be mixed with independent legs (L1/R1)")
            return None
        pairs = max(j.index for j in legs)
        for i in range(1, pairs + 1):
            for s in (("P",) if coupled else ("L", "R")):
                have = {k for k in LEG_JOINTS if (k, i, s) in by}
                leg = f"{s}{i}"
                if not have:
                    self.problem(f"joint {leg}", f"pairs are numbered 1..{pairs}: leg {leg} has no joints")
                elif have == {JointKind.LIFT}:
                    self.problem(f"joint {leg}.lift", f"leg {leg} has a lift but no shoulder ({leg}.shoulder)")
                elif have == {JointKind.SHOULDER}:
                    self.problem(f"joint {leg}.shoulder", f"leg {leg} has a shoulder but no lift ({leg}.lift)")
        body = chain[JointKind.BODY]
        if body and body != list(range(1, pairs)):
            self.problem("joints", f"{pairs} pairs need body joints body1..body{pairs - 1} (or none); "
                                   f"found {', '.join(f'body{i}' for i in body)}")
        return ("legged", pairs, coupled, 0) if not self.problems else None

    def check_values(self, geometry: Geometry | None, gait: GaitDefaults | None,
                     tracking: Tracking | None, bus: BusSettings | None) -> None:
        if geometry is not None:
            for f in fields(Geometry):
                v = getattr(geometry, f.name)
                if f.name in ("body_length_m", "mass_kg", "segment_length_m") and v <= 0:
                    self.problem(f"geometry.{f.name}", f"must be positive, got {v:g}")
                elif f.name != "com_offset_m" and v < 0:  # the centre of mass may sit behind the middle
                    self.problem(f"geometry.{f.name}", f"must not be negative, got {v:g}")
        if gait is not None:
            if gait.freq_hz <= 0:
                self.problem("gait.freq_hz", f"must be positive, got {gait.freq_hz:g}")
            if gait.body_mode not in BodyMode.choices():
                self.problem("gait.body_mode", f"unknown body mode {gait.body_mode!r}"
                             f"{suggest(str(gait.body_mode), BodyMode.choices())} "
                             f"(known: {', '.join(BodyMode.choices())})")
            if not 0.0 <= gait.lift_smoothing <= 0.5:
                self.problem("gait.lift_smoothing", f"must be within 0..0.5, got {gait.lift_smoothing:g}")
            for key in ("ramp_in_min_s", "ramp_out_min_s"):
                if not getattr(gait, key) > 0:
                    self.problem(f"gait.{key}", f"must be positive (seconds), got {getattr(gait, key):g}")
            for key, given in (("D", {"D": gait.D}), ("phi", {"phi": gait.phi})):
                try:
                    check_hildebrand(**given)
                except GaitError as err:
                    self.problem(f"gait.{key}", str(err))
        if tracking is not None:
            for k in ("forward_axis", "up_axis"):
                v = getattr(tracking, k)
                if v not in AXES:
                    self.problem(f"tracking.{k}", f"expected one of {', '.join(AXES)}, got {v!r}{suggest(str(v), AXES)}")
            if tracking.forward_axis[1:] == tracking.up_axis[1:]:
                self.problem("tracking", "forward_axis and up_axis must be different axes")
        if bus is not None and bus.baud_rate not in (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000):
            self.problem("bus.baud_rate", f"{bus.baud_rate} is not a Dynamixel baud rate")


def _key_line(node: Any, key: str) -> int | None:
    return getattr(node, "key_lines", {}).get(key)


def _is_float_type(annotation: Any) -> bool:
    return str(annotation).startswith("float")
