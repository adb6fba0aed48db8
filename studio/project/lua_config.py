"""Importing the iTaSC 2.0 Lua configuration (``itasc_configuration.lua``) as a project.

The file runs in an embedded Lua (lupa, Lua 5.4) inside a sandbox: its global environment
holds only the configuration calls (``rtt.Variable("KDL.Frame")`` with ``:fromtab``,
``rfsm.simple_state{entry=...}``, ``addRobot``, ``addObjectFrame``,
``addVirtualKinematicChain``, ``addConstraintController``, ``addSolver``) and the safe part
of the Lua base library (no ``os``, ``io``, ``require``, ``load``, ``loadfile``,
``dofile``, ``loadstring``, ``debug``, ``package``, ``collectgarbage``, ``string.dump``).
Any other name is an error at its line. Python objects are never reachable from the file,
text chunks only (no bytecode), and the run is bounded in instructions and memory.

The ``entry`` function of the returned ``rfsm.simple_state`` is called once; the calls it
makes are recorded with their line and become the project's robots, objects, object
frames, VKCs (cartesian), constraint-controllers (all feature coordinates, active, no
trajectory = hold the pose they start at) and solver, under the file's names.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.project.errors import ProjectError
from studio.project.files import atomic_write_text

MAX_INSTRUCTIONS = 50_000_000
MAX_MEMORY = 64 * 1024 * 1024

_SAFE_GLOBALS = (
    "assert",
    "error",
    "ipairs",
    "next",
    "pairs",
    "pcall",
    "print",
    "rawequal",
    "rawget",
    "rawlen",
    "rawset",
    "select",
    "setmetatable",
    "getmetatable",
    "tonumber",
    "tostring",
    "type",
    "xpcall",
    "_VERSION",
)
_SAFE_LIBRARIES = ("string", "table", "math", "utf8", "coroutine")

#: Lua code of the host: builds the sandbox and the configuration calls around ``record``.
_HOST = r"""
local record, chunk_name, max_instructions = ...
local getinfo, sethook = debug.getinfo, debug.sethook
local safe_globals, safe_libraries = %s, %s

local function line() local info = getinfo(3, "l"); return info and info.currentline or 0 end
local function check(value, kind, what, fn)
  if type(value) ~= kind then
    error(fn .. ": " .. what .. " must be a " .. kind .. ", got " .. type(value), 3)
  end
end

local env = {}
for _, name in ipairs(safe_globals) do env[name] = _G[name] end
env.print = function(...) end
for _, name in ipairs(safe_libraries) do
  local copy = {}
  for key, value in pairs(_G[name]) do copy[key] = value end
  env[name] = copy
end
env.string.dump = nil

local FRAME = {}
local function new_frame()
  local frame = {M = {X_x=1, Y_x=0, Z_x=0, X_y=0, Y_y=1, Z_y=0, X_z=0, Y_z=0, Z_z=1},
                 p = {X=0, Y=0, Z=0}}
  function frame:fromtab(t)
    if type(t) ~= "table" then error("fromtab: expects a table {M={...}, p={...}}", 2) end
    for _, key in ipairs({"X_x","Y_x","Z_x","X_y","Y_y","Z_y","X_z","Y_z","Z_z"}) do
      if t.M ~= nil then
        local v = t.M[key]
        if v ~= nil and type(v) ~= "number" then
          error("fromtab: M." .. key .. " must be a number", 2)
        end
        if v ~= nil then self.M[key] = v end
      end
    end
    for _, key in ipairs({"X","Y","Z"}) do
      if t.p ~= nil then
        local v = t.p[key]
        if v ~= nil and type(v) ~= "number" then
          error("fromtab: p." .. key .. " must be a number", 2)
        end
        if v ~= nil then self.p[key] = v end
      end
    end
    return self
  end
  FRAME[frame] = true
  return frame
end

env.rtt = {Variable = function(kind)
  if kind ~= "KDL.Frame" then
    error("rtt.Variable: only \"KDL.Frame\" is supported, got " .. tostring(kind), 2)
  end
  return new_frame()
end}

local state = nil
env.rfsm = {simple_state = function(t)
  if type(t) ~= "table" then
    error("rfsm.simple_state: expects a table {entry=function() ... end}", 2)
  end
  state = t
  return t
end}

local function report(ok, message, level)
  if not ok then error(message, level) end
end

env.addRobot = function(name, location)
  check(name, "string", "the robot name", "addRobot")
  local M, p = {1,0,0,0,1,0,0,0,1}, {0,0,0}
  if location ~= nil then
    if not FRAME[location] then
      error("addRobot: the location must be a rtt.Variable(\"KDL.Frame\")", 2)
    end
    local m = location.M
    M = {m.X_x, m.Y_x, m.Z_x, m.X_y, m.Y_y, m.Z_y, m.X_z, m.Y_z, m.Z_z}
    p = {location.p.X, location.p.Y, location.p.Z}
  end
  report(record("addRobot", line(), name, M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9],
                p[1], p[2], p[3]))
end
env.addObjectFrame = function(name, segment, robot)
  check(name, "string", "the object frame name", "addObjectFrame")
  check(segment, "string", "the segment", "addObjectFrame")
  check(robot, "string", "the robot name", "addObjectFrame")
  report(record("addObjectFrame", line(), name, segment, robot))
end
env.addVirtualKinematicChain = function(name, o1, o2)
  check(name, "string", "the VKC name", "addVirtualKinematicChain")
  check(o1, "string", "o1", "addVirtualKinematicChain")
  check(o2, "string", "o2", "addVirtualKinematicChain")
  report(record("addVirtualKinematicChain", line(), name, o1, o2))
end
env.addConstraintController = function(name, o1, o2, vkc, priority)
  check(name, "string", "the CC name", "addConstraintController")
  check(o1, "string", "o1", "addConstraintController")
  check(o2, "string", "o2", "addConstraintController")
  check(vkc, "string", "the VKC name", "addConstraintController")
  check(priority, "number", "the priority", "addConstraintController")
  report(record("addConstraintController", line(), name, o1, o2, vkc, priority))
end
env.addSolver = function(name)
  check(name, "string", "the solver name", "addSolver")
  report(record("addSolver", line(), name))
end

setmetatable(env, {
  __index = function(_, key)
    error("unknown name '" .. tostring(key) .. "': the configuration may only use " ..
          "rtt.Variable, rfsm.simple_state, addRobot, addObjectFrame, " ..
          "addVirtualKinematicChain, addConstraintController, addSolver and the Lua base " ..
          "library (no os, io, require, load, dofile, debug, package)", 2)
  end,
})

return function(source)
  local chunk, problem = load(source, "=" .. chunk_name, "t", env)
  if chunk == nil then return false, problem end
  sethook(function() error("the configuration runs too long (instruction limit)", 2) end,
          "", max_instructions)
  local ok, result = pcall(chunk)
  if ok then
    local s = state
    if type(result) == "table" then s = result end
    if s == nil then
      ok, result = false, chunk_name ..
        ": the file must return rfsm.simple_state{entry=function() ... end}"
    elseif type(s.entry) == "function" then
      ok, result = pcall(s.entry)
    end
  end
  sethook()
  if ok then return true, nil end
  return false, tostring(result)
end
"""


#: Chunk name of the file inside Lua (replaced by the file's path in messages).
_CHUNK = "ITASC_CONFIGURATION"


class LuaImportError(ProjectError):
    """The Lua configuration could not be run or turned into a project."""


@dataclass
class Call:
    """One configuration call of the file, with its line."""

    function: str
    line: int
    args: tuple[Any, ...]


@dataclass
class Configuration:
    """The calls a configuration file made, in order."""

    file: str
    calls: list[Call] = field(default_factory=list)

    def of(self, function: str) -> list[Call]:
        """The calls of one function."""
        return [call for call in self.calls if call.function == function]


def _lua_runtime() -> Any:
    lua54 = importlib.import_module("lupa.lua54")

    def refuse(obj: object, name: object, setting: bool) -> object:
        raise AttributeError("Python objects are not accessible from the configuration")

    return lua54.LuaRuntime(
        register_eval=False,
        register_builtins=False,
        unpack_returned_tuples=True,
        attribute_filter=refuse,
        max_memory=MAX_MEMORY,
    )


def run_configuration(path: Path) -> Configuration:
    """Run a Lua configuration file in the sandbox and record its calls.

    Raises:
        LuaImportError: the file cannot be read, has a syntax error, calls something that is
            not available, or fails (``file:line: message``).
    """
    try:
        source = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise LuaImportError(f"{path}: cannot read the file: {error}") from error
    config = Configuration(str(path))

    def record(function: str, line: int, *args: Any) -> tuple[bool, str | None]:
        config.calls.append(Call(str(function), int(line), tuple(args)))
        return True, None

    lua = _lua_runtime()
    host = lua.execute(
        _HOST % (_lua_list(_SAFE_GLOBALS), _lua_list(_SAFE_LIBRARIES)),
        record,
        _CHUNK,  # Lua shortens long chunk names: the path is put back below
        MAX_INSTRUCTIONS,
    )
    try:
        ok, message = host(source)
    except Exception as error:  # lupa.LuaError, LuaMemoryError
        raise LuaImportError(f"{path}: {error}") from None
    if not ok:
        text = str(message).replace(f"{_CHUNK}:", f"{path}:")
        if not text.startswith(f"{path}:"):
            text = f"{path}: {text}"  # e.g. "not enough memory" has no position
        raise LuaImportError(text)
    return config


def _lua_list(items: tuple[str, ...]) -> str:
    return "{" + ", ".join(f'"{item}"' for item in items) + "}"


# ============================================================================ the project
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
    problems: list[str] = []
    where = config.file

    def problem(call: Call, message: str) -> None:
        problems.append(f"{where}:{call.line}: {call.function}: {message}")

    data: dict[str, Any] = {
        "format": 1,
        "name": Path(config.file).stem,
        "description": f"imported from {Path(config.file).name} (iTaSC 2.0 configuration)",
        "rate_hz": 500,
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
            {"name": name, "o1": o1, "o2": o2, "chain": "cartesian"}
        )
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
                "kp": 10.0,
                "active": True,
            }
        )
    solvers = config.of("addSolver")
    if len(solvers) > 1:
        problem(solvers[1], "only one solver is supported")
    data["solver"] = {"name": solvers[0].args[0] if solvers else "Solver", "type": "wdls"}
    if problems:
        raise LuaImportError("\n".join(problems))
    return data


def project_text(data: Mapping[str, Any], source: str) -> str:
    """The project file of imported data: commented, poses and lists in flow style."""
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
    root.yaml_set_start_comment(
        f"Imported from {source} by itasc-studio import-lua.\n"
        "The CCs hold the pose they start in (no trajectory) and are active from the start;\n"
        "give them a trajectory (and a skill to switch them) to make the robot move."
    )
    return dump_yaml(root)


def import_lua(
    path: Path,
    robots: Mapping[str, str],
    out: Path,
    *,
    segments: Mapping[str, str] | None = None,
    force: bool = False,
) -> Path:
    """Run a Lua configuration and write the project it describes to ``out/project.yaml``.

    The written project is validated (and built); if it does not validate the file is
    removed again and the problems are raised.

    Raises:
        LuaImportError: the file fails, or the calls do not make a valid project.
    """
    from studio.project.validation import validate_document
    from studio.project.yaml_io import PROJECT_FILE, ProjectDocument

    target = out / PROJECT_FILE
    if target.exists() and not force:
        raise LuaImportError(f"{target} exists already (pass --force to overwrite it)")
    config = run_configuration(path)
    absolute = {
        name: (str(Path(model).resolve()) if model.lower().endswith(".urdf") else model)
        for name, model in robots.items()
    }
    data = project_from_configuration(config, absolute, segments)
    text = project_text(data, path.name)
    out.mkdir(parents=True, exist_ok=True)
    previous = target.read_bytes() if target.exists() else None
    atomic_write_text(target, text, backup=previous is not None)
    issues = validate_document(ProjectDocument.load(out), build=True)
    if issues:
        if previous is None:
            target.unlink()
        else:
            target.write_bytes(previous)
        raise LuaImportError("\n".join(str(issue) for issue in issues))
    return target
