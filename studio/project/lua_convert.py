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
    from studio.project.validation import BodyInfo, robot_info
    from studio.scene.objects import READY_OBJECTS, make_ready_object

    segments = dict(segments or {})
    choices = choices or ImportChoices()
    chains = dict(choices.chains or {})
    problems: list[str] = []
    where = config.file

    def problem(call: Call, message: str) -> None:
        problems.append(f"{where}:{call.line}: {call.function}: {message}")

    data: dict[str, Any] = {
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
    infos: dict[str, BodyInfo] = {}
    for call in config.of("addRobot"):
        name = call.args[0]
        values = [float(v) for v in call.args[1:13]]
        if not all(math.isfinite(v) for v in values):
            problem(call, f"the location of {name!r} must be finite numbers")
            continue
        try:
            rpy = _rpy(values[:9], f"{where}:{call.line}")
        except LuaImportError as error:
            problems.append(f"{error}")
            continue
        base = {"xyz": [v + 0.0 for v in values[9:12]], "rpy": rpy}
        model = robots.get(name)
        if model is None:
            problem(call, f"no model for robot component {name!r}: give --robots {name}=MODEL")
            continue
        if model in READY_OBJECTS:
            infos[name] = BodyInfo(tuple(make_ready_object(model, name).segment_names()))
            data["objects"].append({"name": name, "model": model, "base": base})
        else:
            try:
                infos[name] = robot_info(model, project_dir)
            except (ValueError, OSError) as error:
                problem(call, f"robot {name!r}: {error}")
                continue
            data["robots"].append({"name": name, "model": model, "base": base})
    unused = sorted(set(robots) - {call.args[0] for call in config.of("addRobot")})
    if unused:
        problems.append(f"{where}: --robots names {', '.join(unused)}, which the file does not add")
    for call in config.of("addObjectFrame"):
        name, segment, body = call.args
        key = f"{body}.{segment}"
        mapped = segments.pop(key, segment)
        info = infos.get(body)
        if info is None:
            if body not in robots:
                problem(call, f"unknown robot {body!r} (add it with addRobot first)")
            continue
        if mapped not in info.segments:
            hint = (
                f" (--segment {key}=...)" if mapped == segment else f" (mapped by --segment {key})"
            )
            problem(
                call,
                f"{body!r} has no segment {mapped!r}{hint}; its links and frames are: "
                f"{', '.join(info.segments)}",
            )
            continue
        data["object_frames"].append({"name": name, "body": body, "segment": mapped})
    if segments:
        problems.append(
            f"{where}: --segment {', '.join(sorted(segments))} matches no "
            "addObjectFrame of the file"
        )
    for call in config.of("addVirtualKinematicChain"):
        name, o1, o2 = call.args
        data["virtual_kinematic_chains"].append(
            {"name": name, "o1": o1, "o2": o2, "chain": chains.pop(name, DEFAULT_CHAIN)}
        )
    if chains:
        problems.append(f"{where}: --vkc {', '.join(sorted(chains))} matches no "
                        "addVirtualKinematicChain of the file")
    for call in config.of("addConstraintController"):
        name, o1, o2, vkc, priority = call.args
        if float(priority) != int(priority) or int(priority) < 1:
            problem(call, f"the priority must be a whole number >= 1, got {priority}")
            continue
        data["constraint_controllers"].append(
            {
                "name": name,
                "vkc": vkc,
                "o1": o1,
                "o2": o2,
                "priority": int(priority),
                "kp": DEFAULT_KP if choices.kp is None else float(choices.kp),
                "active": True if choices.active is None else choices.active,
            }
        )
    solvers = config.of("addSolver")
    if len(solvers) > 1:
        problem(solvers[1], "only one solver is supported")
    data["solver"] = {"name": solvers[0].args[0] if solvers else "Solver",
                      "type": DEFAULT_SOLVER}
    if problems:
        raise LuaImportError("\n".join(problems))
    return data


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
