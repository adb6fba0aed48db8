"""A bounded property-based fuzzer (hypothesis) over project.yaml, task.yaml and the Lua
import: whatever the text, the reader ends with a result or its one error type — no other
exception (a traceback), no hang, bounded memory."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest
from hostile import MANIFEST, lua_file, package_zip
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from studio.project.errors import ProjectError
from studio.project.lua_config import LuaImportError
from studio.project.lua_sandbox import execute_source
from studio.project.packages import PackageError, read_package_bytes
from studio.project.validation import validate_document
from studio.project.yaml_io import ProjectDocument

#: Pieces YAML is made of, the format's keys among them, and the hostile ones.
YAML_PIECES = [
    "name: ", "rate_hz: ", "robots:", "- ", "  ", "\n", "{", "}", "[", "]", ", ", ": ",
    "&a ", "*a", "&b ", "*b", "<<: ", "!!python/object:os.system ", "!!str ", "'", '"',
    "#", "1e300", "-0", ".nan", ".inf", "9" * 80, "null", "true", "x", "panda", "\x00",
    "\t", "|\n  ", "? ", "---\n", "...\n", "%YAML 1.1\n", "kp: ", "priority: ", "skills: ",
    "../", "/etc/", "constraint_controllers:", "virtual_kinematic_chains:", "o1: ", "\u2028",
]
LUA_PIECES = [
    "addRobot(", "addObjectFrame(", "addSolver(", "addVirtualKinematicChain(",
    "addConstraintController(", "'Robot'", "'ee'", "'S'", "1", "0/0", "math.huge", "-1",
    ", ", ")", "(", "\n", " ", "local f = rtt.Variable('KDL.Frame') ", "f", ":fromtab({})",
    "{", "}", "pcall(", "function() ", " end", "error(", "setmetatable({}, {})", "'\\0'",
    "string.rep('x', 10)", "for i = 1, 3 do ", "if true then ", "return ", "..", "#",
    "coroutine.wrap(", "os", "_G", "('').dump", "nil", "{M={X_x='a'}}", "end ",
]


def pieces(alphabet: list[str], most: int) -> st.SearchStrategy[str]:
    return st.lists(st.sampled_from(alphabet) | st.text(max_size=4), max_size=most).map("".join)


def _status_mb(field: str) -> float:
    """A memory figure of this process from /proc/self/status (VmHWM, VmRSS) [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise LookupError(field)


def _reset_peak() -> bool:
    """Resets the process's peak resident size (Linux: ``5`` into clear_refs)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


@dataclass(frozen=True)
class MemoryMark:
    """A memory figure taken before the fuzzers: which /proc field, and its value [MB]."""

    field: str
    mb: float


@pytest.fixture(scope="module", autouse=True)
def memory_at_start() -> MemoryMark:
    """Memory before the first fuzzer of this module runs [MB].

    The worker process ran other test files before this one (xdist), so its lifetime
    peak says nothing about the fuzzers: the peak is reset here when the kernel allows,
    and otherwise the resident size is compared.
    """
    field = "VmHWM" if _reset_peak() else "VmRSS"
    return MemoryMark(field, _status_mb(field))


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(text=pieces(YAML_PIECES, 60))
def test_project_yaml_never_raises_anything_but_its_errors(
    tmp_path_factory: pytest.TempPathFactory, text: str
) -> None:
    try:
        document = ProjectDocument(Path("project.yaml"), text)
        issues = validate_document(document)
    except ProjectError as error:
        assert str(error)
        return
    assert all(str(issue) for issue in issues)


@settings(max_examples=120, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(extra=pieces(YAML_PIECES, 40), replace=st.booleans())
def test_task_yaml_never_raises_anything_but_package_errors(extra: str, replace: bool) -> None:
    text = extra if replace else MANIFEST + extra
    try:
        read_package_bytes(package_zip({"task.yaml": text}), "fuzz.zip")
    except PackageError as error:
        assert str(error).startswith("fuzz.zip")


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(body=pieces(LUA_PIECES, 25))
def test_lua_import_never_raises_anything_but_lua_errors(body: str) -> None:
    """The sandbox's Lua and value checks in this process (``execute_source``, the worker's
    job): a bug there is a traceback here, where the worker would turn it into a message,
    and a case costs milliseconds instead of a worker process. The pieces hold no
    unbounded loop; the worker's own limits are rows 5 and 8 (test_rows.py)."""
    path = "fuzz/config.lua"
    try:
        config = execute_source(lua_file(body), path)
    except LuaImportError as error:
        message = str(error)
        assert message.startswith(path)
        return
    for call in config.calls:
        assert all(isinstance(a, str | float) for a in call.args)


def test_the_fuzzers_memory_stayed_bounded(memory_at_start: MemoryMark) -> None:
    """Runs after the fuzzers of this module (file order): the process grew < 300 MB."""
    assert _status_mb(memory_at_start.field) - memory_at_start.mb < 300
