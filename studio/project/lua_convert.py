"""Turning the calls of an iTaSC 2.0 Lua configuration into a project, saying what is assumed.

The file names robots, object frames, VKCs, CCs and a solver, but not what the studio needs
besides: a model per robot, the chain of each VKC, gains, activation, the solver type. Each
such value is an **assumption** (:class:`Assumption`): it is chosen by an option when one
is given (``--robots``, ``--segment``, ``--vkc NAME=CHAIN``, ``--kp``, ``--inactive``) and
otherwise defaulted (chain ``cartesian``, ``kp: 10``, ``active: true``, solver ``wdls``,
``rate_hz: 500``); every default is written into the project as a YAML comment at the top
and returned to the command, which prints it. Nothing is invented silently.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studio.project.cross_checks import BodyInfo, robot_info
from studio.project.lua_sandbox import Call, Configuration, LuaImportError

#: Defaults of what the file does not say.
DEFAULT_CHAIN = "cartesian"
DEFAULT_KP = 10.0
DEFAULT_RATE_HZ = 500
DEFAULT_SOLVER = "wdls"


@dataclass(frozen=True)
class Assumption:
    """A value the file does not give, the one chosen, and the option that chooses it."""

    what: str
    value: str
    option: str

    def __str__(self) -> str:
        return f"{self.what}: {self.value} (assumed; {self.option})"


@dataclass(frozen=True)
class ImportChoices:
    """What the command line chose (None: the default, recorded as an assumption)."""

    chains: Mapping[str, str] | None = None
    kp: float | None = None
    active: bool | None = None


def assumptions_of(data: Mapping[str, Any], choices: ImportChoices) -> list[Assumption]:
    """The defaults that filled in ``data`` (what no option chose)."""
    chains = dict(choices.chains or {})
    found: list[Assumption] = [
        Assumption("rate_hz", str(data.get("rate_hz")), "edit rate_hz in project.yaml"),
        Assumption("solver type", str(data["solver"]["type"]),
                   "edit solver.type (wdls, weighted_qp, cascade_qp)"),
    ]
    for vkc in data["virtual_kinematic_chains"]:
        if vkc["name"] not in chains:
            found.append(Assumption(f"VKC {vkc['name']} chain", vkc["chain"],
                                    f"--vkc {vkc['name']}=CHAIN"))
    for cc in data["constraint_controllers"]:
        if choices.kp is None:
            found.append(Assumption(f"CC {cc['name']} kp", f"{cc['kp']:g}", "--kp VALUE"))
        if choices.active is None:
            found.append(Assumption(f"CC {cc['name']} active", "true", "--inactive"))
        found.append(Assumption(f"CC {cc['name']} outputs", "all feature coordinates, no "
                                "trajectory (holds its start pose)", "edit the CC"))
    return found


def parse_mapping(text: str, option: str) -> dict[str, str]:
    """``"Robot=panda,Table=table"`` → ``{"Robot": "panda", "Table": "table"}``."""
    result: dict[str, str] = {}
    for item in text.split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise LuaImportError(f"{option} {item!r}: expected NAME=VALUE")
        result[key.strip()] = value.strip()
    return result


def _rpy(matrix: list[float], where: str) -> list[float]:
    import numpy as np
    import pinocchio as pin

    R = np.array(matrix, dtype=float).reshape(3, 3)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise LuaImportError(f"{where}: the rotation M is not a rotation matrix")
    return [float(v) + 0.0 for v in pin.rpy.matrixToRpy(R)]


def project_from_configuration(
    config: Configuration,
    robots: Mapping[str, str],
    segments: Mapping[str, str] | None = None,
    *,
    project_dir: Path | None = None,
    choices: ImportChoices | None = None,
) -> dict[str, Any]:
    """The project data (plain) of a run configuration.

    ``robots`` gives the model of each robot component (``Robot=panda``; a ready object
    such as ``table`` makes it an object); ``segments`` maps ``BODY.SEGMENT`` of the file
    to a segment of the model (``Robot.ee=panda_hand``).

    Raises:
        LuaImportError: every problem, one per line (``file:line: message``).
    """
    converter = _Converter(config, robots, dict(segments or {}), project_dir,
                           choices or ImportChoices())
    converter.bodies()
    converter.object_frames()
    converter.vkcs()
    converter.ccs()
    converter.solver()
    if converter.problems:
        raise LuaImportError("\n".join(converter.problems))
    return converter.data


class _Converter:
    """The project data being made from a configuration's calls, and the problems found
    (every one, so that the user fixes them all at once)."""

    def __init__(self, config: Configuration, robots: Mapping[str, str],
                 segments: dict[str, str], project_dir: Path | None,
                 choices: ImportChoices) -> None:
        self.config = config
        self.robots = robots
        self.segments = segments  # what is left matches no addObjectFrame
        self.project_dir = project_dir
        self.choices = choices
        self.chains = dict(choices.chains or {})  # what is left matches no VKC
        self.problems: list[str] = []
        self.where = config.file
        self.infos: dict[str, BodyInfo] = {}
        self.data: dict[str, Any] = {
            "format": 1,
            "name": Path(config.file).stem,
            "description": f"imported from {Path(config.file).name} (iTaSC 2.0 configuration)",
            "rate_hz": DEFAULT_RATE_HZ,
            "robots": [],
            "objects": [],
            "object_frames": [],
            "virtual_kinematic_chains": [],
            "constraint_controllers": [],
        }

    def problem(self, call: Call, message: str) -> None:
        self.problems.append(f"{self.where}:{call.line}: {call.function}: {message}")

    def bodies(self) -> None:
        """``addRobot``: a robot, or an object when its model is a ready object."""
        for call in self.config.of("addRobot"):
            self.body(call)
        unused = sorted(set(self.robots) - {call.args[0] for call in self.config.of("addRobot")})
        if unused:
            self.problems.append(
                f"{self.where}: --robots names {', '.join(unused)}, which the file does not add")

    def body(self, call: Call) -> None:
        from studio.scene.objects import READY_OBJECTS, make_ready_object

        name = call.args[0]
        values = [float(v) for v in call.args[1:13]]
        if not all(math.isfinite(v) for v in values):
            self.problem(call, f"the location of {name!r} must be finite numbers")
            return
        try:
            rpy = _rpy(values[:9], f"{self.where}:{call.line}")
        except LuaImportError as error:
            self.problems.append(f"{error}")
            return
        base = {"xyz": [v + 0.0 for v in values[9:12]], "rpy": rpy}
        model = self.robots.get(name)
        if model is None:
            self.problem(call, f"no model for robot component {name!r}: give --robots "
                         f"{name}=MODEL")
            return
        if model in READY_OBJECTS:
            self.infos[name] = BodyInfo(tuple(make_ready_object(model, name).segment_names()))
            self.data["objects"].append({"name": name, "model": model, "base": base})
            return
        try:
            self.infos[name] = robot_info(model, self.project_dir)
        except (ValueError, OSError) as error:
            self.problem(call, f"robot {name!r}: {error}")
            return
        self.data["robots"].append({"name": name, "model": model, "base": base})

    def object_frames(self) -> None:
        """``addObjectFrame``: a frame on a body's segment (renamed by ``--segment``)."""
        for call in self.config.of("addObjectFrame"):
            name, segment, body = call.args
            key = f"{body}.{segment}"
            mapped = self.segments.pop(key, segment)
            info = self.infos.get(body)
            if info is None:
                if body not in self.robots:
                    self.problem(call, f"unknown robot {body!r} (add it with addRobot first)")
                continue
            if mapped not in info.segments:
                hint = (f" (--segment {key}=...)" if mapped == segment
                        else f" (mapped by --segment {key})")
                self.problem(call, f"{body!r} has no segment {mapped!r}{hint}; its links and "
                             f"frames are: {', '.join(info.segments)}")
                continue
            self.data["object_frames"].append({"name": name, "body": body, "segment": mapped})
        if self.segments:
            self.problems.append(
                f"{self.where}: --segment {', '.join(sorted(self.segments))} matches no "
                "addObjectFrame of the file"
            )

    def vkcs(self) -> None:
        """``addVirtualKinematicChain``: its chain from ``--vkc`` (default cartesian)."""
        for call in self.config.of("addVirtualKinematicChain"):
            name, o1, o2 = call.args
            self.data["virtual_kinematic_chains"].append(
                {"name": name, "o1": o1, "o2": o2, "chain": self.chains.pop(name, DEFAULT_CHAIN)}
            )
        if self.chains:
            self.problems.append(f"{self.where}: --vkc {', '.join(sorted(self.chains))} matches "
                                 "no addVirtualKinematicChain of the file")

    def ccs(self) -> None:
        """``addConstraintController``: its priority; gains and activation assumed."""
        choices = self.choices
        for call in self.config.of("addConstraintController"):
            name, o1, o2, vkc, priority = call.args
            if float(priority) != int(priority) or int(priority) < 1:
                self.problem(call, f"the priority must be a whole number >= 1, got {priority}")
                continue
            self.data["constraint_controllers"].append({
                "name": name,
                "vkc": vkc,
                "o1": o1,
                "o2": o2,
                "priority": int(priority),
                "kp": DEFAULT_KP if choices.kp is None else float(choices.kp),
                "active": True if choices.active is None else choices.active,
            })

    def solver(self) -> None:
        """``addSolver``: one, named as in the file, of the default type."""
        solvers = self.config.of("addSolver")
        if len(solvers) > 1:
            self.problem(solvers[1], "only one solver is supported")
        self.data["solver"] = {"name": solvers[0].args[0] if solvers else "Solver",
                               "type": DEFAULT_SOLVER}


def project_text(
    data: Mapping[str, Any], source: str, assumptions: Sequence[Assumption] = ()
) -> str:
    """The project file of imported data: commented (the assumptions listed at the top),
    poses and lists in flow style."""
    from ruamel.yaml.comments import CommentedMap, CommentedSeq

    from studio.project.yaml_io import dump_yaml

    def flow(value: Any) -> Any:
        if isinstance(value, dict):
            mapping = CommentedMap(value)
            mapping.fa.set_flow_style()
            return mapping
        seq = CommentedSeq(value)
        seq.fa.set_flow_style()
        return seq

    root = CommentedMap()
    for key, value in data.items():
        if isinstance(value, list):
            items = CommentedSeq()
            for item in value:
                entry = CommentedMap()
                for k, v in item.items():
                    entry[k] = flow(v) if isinstance(v, dict | list) else v
                items.append(entry)
            root[key] = items
        elif isinstance(value, dict):
            root[key] = CommentedMap(value)
        else:
            root[key] = value
    lines = [
        f"Imported from {source} by itasc-studio import-lua.",
        "The CCs hold the pose they start in (no trajectory); give them a trajectory (and a",
        "skill to switch them) to make the robot move.",
    ]
    if assumptions:
        lines.append("Assumed (the file does not say; the option in brackets chooses it):")
        lines.extend(f"  {a.what}: {a.value}  [{a.option}]" for a in assumptions)
    root.yaml_set_start_comment("\n".join(lines))
    return dump_yaml(root)



__all__ = [
    "Assumption",
    "ImportChoices",
    "assumptions_of",
    "parse_mapping",
    "project_from_configuration",
    "project_text",
]
