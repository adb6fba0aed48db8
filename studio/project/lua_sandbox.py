"""Running an iTaSC 2.0 Lua configuration in a sandbox: its calls, recorded and checked.

The file runs in an embedded Lua (lupa, Lua 5.4) whose global environment holds only the
configuration calls (``rtt.Variable("KDL.Frame")`` with ``:fromtab``,
``rfsm.simple_state{entry=...}``, ``addRobot``, ``addObjectFrame``,
``addVirtualKinematicChain``, ``addConstraintController``, ``addSolver``) and the safe part
of the Lua base library (no ``os``, ``io``, ``require``, ``load``, ``loadfile``,
``dofile``, ``loadstring``, ``debug``, ``package``, ``collectgarbage``, ``string.dump`` —
not even through the strings' metatable: ``("").dump`` is nil). Python objects are never
reachable from the file, text chunks only (no bytecode).

Limits that cannot be escaped: the Lua runs in a worker process
(:mod:`studio.project.sandbox`) killed after :data:`TIMEOUT_S` of wall-clock time and
limited to :data:`MEMORY_BYTES` of extra address space (``RLIMIT_AS``), so a loop inside
``pcall``, in a coroutine, in a ``__gc`` finalizer or an error's ``__tostring``, or a
backtracking ``string.find`` is stopped like any other; inside it, an instruction hook and
Lua's own memory limit give the usual messages first. At most :data:`MAX_CALLS`
configuration calls are recorded.

Every value crossing into Python is checked at the call (:data:`SIGNATURES`): names are
printable strings without NUL of at most 128 characters, numbers are finite; a violation
is an error at the call's line. Every error is ``file:line: message``.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.project.bounds import MAX_NAME_CHARS
from studio.project.errors import ProjectError
from studio.project.sandbox import SandboxError, WorkerError, run_limited

#: Lua instructions a run may take (the manual's file takes about 20,000; a tight loop
#: reaches the limit in well under a second, before the wall-clock limit)
MAX_INSTRUCTIONS = 10_000_000
MAX_MEMORY = 64 * 1024 * 1024
#: Wall-clock limit of running a configuration [s] (the manual's file runs in milliseconds;
#: with the CLI's own start it stays within 5 s), and its memory [bytes].
TIMEOUT_S = 2.0
MEMORY_BYTES = 256 << 20
#: Configuration calls a file may make.
MAX_CALLS = 10_000
#: Size of a configuration file [bytes].
MAX_SOURCE_BYTES = 1 << 20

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
-- ("").dump would reach the real string library through the strings' metatable
local string_metatable = getmetatable("")
string_metatable.__index = env.string
string_metatable.__metatable = false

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

local function report(ok, message)
  if not ok then error(message, 3) end  -- at the line of the file's call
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
  local exhausted = nil  -- the line where the limit struck (pcall cannot undo it)
  sethook(function()
    exhausted = exhausted or getinfo(2, "l").currentline
    error("the configuration runs too long (instruction limit)", 2)
  end, "", max_instructions)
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
  if exhausted and ok then
    ok, result = false, chunk_name .. ":" .. tostring(exhausted) ..
      ": the configuration runs too long (instruction limit)"
  end
  if ok then return true, nil end
  return false, tostring(result)
end
"""



#: Chunk name of the file inside Lua (replaced by the file's path in messages).
_CHUNK = "ITASC_CONFIGURATION"

#: What each configuration call passes to Python: "name" (a printable string) or "number"
#: (finite), in order.
SIGNATURES: dict[str, tuple[str, ...]] = {
    "addRobot": ("name",) + ("number",) * 12,
    "addObjectFrame": ("name", "name", "name"),
    "addVirtualKinematicChain": ("name", "name", "name"),
    "addConstraintController": ("name", "name", "name", "name", "number"),
    "addSolver": ("name",),
}
_WHAT = {
    "addRobot": ("the robot name",) + ("the location",) * 12,
    "addObjectFrame": ("the object frame name", "the segment", "the robot name"),
    "addVirtualKinematicChain": ("the VKC name", "o1", "o2"),
    "addConstraintController": ("the CC name", "o1", "o2", "the VKC name", "the priority"),
    "addSolver": ("the solver name",),
}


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


def value_problem(function: str, args: tuple[Any, ...]) -> str | None:
    """Why the values a call passes are refused (None: they are fine)."""
    kinds = SIGNATURES.get(function)
    if kinds is None or len(args) != len(kinds):
        return f"{function}: unexpected arguments"
    for kind, what, value in zip(kinds, _WHAT[function], args, strict=True):
        if kind == "number":
            if isinstance(value, bool) or not isinstance(value, int | float):
                return f"{function}: {what} must hold numbers, got {type(value).__name__}"
            if not math.isfinite(value):
                return f"{function}: {what} must be a finite number, got {value}"
        else:
            if not isinstance(value, str):
                return f"{function}: {what} must be a string"
            if not value or len(value) > MAX_NAME_CHARS or not value.isprintable():
                return (f"{function}: {what} must be 1 to {MAX_NAME_CHARS} printable characters "
                        f"(no NUL), got {value[:40]!r}")
    return None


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


def _lua_list(items: tuple[str, ...]) -> str:
    return "{" + ", ".join(f'"{item}"' for item in items) + "}"


def execute_source(source: str, file: str) -> Configuration:
    """Run ``source`` in this process's Lua and record its calls (the worker's job).

    Raises:
        LuaImportError: ``file:line: message``.
    """
    config = Configuration(file)

    def record(function: str, line: int, *args: Any) -> tuple[bool, str | None]:
        if len(config.calls) >= MAX_CALLS:
            return False, f"more than {MAX_CALLS} configuration calls"
        problem = value_problem(str(function), tuple(args))
        if problem is not None:
            return False, problem
        plain = tuple(float(a) if isinstance(a, int | float) else str(a) for a in args)
        config.calls.append(Call(str(function), int(line), plain))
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
        raise LuaImportError(_located(str(error), file)) from None
    if not ok:
        raise LuaImportError(_located(str(message), file))
    return config


def _located(message: str, file: str) -> str:
    """``file:line: message`` (the chunk name replaced; a position-less message at line 0
    would be wrong, so it gets just the file)."""
    text = " ".join(message.replace(f"{_CHUNK}:", f"{file}:").split())[:500]
    return text if text.startswith(f"{file}:") else f"{file}: {text}"


def run_configuration(path: Path) -> Configuration:
    """Run a Lua configuration file in the sandbox (a worker process) and record its calls.

    Raises:
        LuaImportError: the file cannot be read, has a syntax error, calls something that is
            not available, passes a bad value, runs too long or needs too much memory
            (``file:line: message``).
    """
    try:
        if path.stat().st_size > MAX_SOURCE_BYTES:
            raise LuaImportError(f"{path}: more than {MAX_SOURCE_BYTES >> 20} MB")
        source = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise LuaImportError(f"{path}: cannot read the file: {error}") from error
    try:
        return run_limited(execute_source, source, str(path), timeout_s=TIMEOUT_S,
                           memory_bytes=MEMORY_BYTES)
    except WorkerError as error:
        raise LuaImportError(str(error) if str(error).startswith(f"{path}")
                             else f"{path}: {error}") from None
    except SandboxError as error:
        raise LuaImportError(f"{path}: the configuration {error}") from None


__all__ = [
    "SIGNATURES",
    "Call",
    "Configuration",
    "LuaImportError",
    "execute_source",
    "run_configuration",
    "value_problem",
]
