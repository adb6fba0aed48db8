"""Hostile inputs of issue 15's table, generated small (nothing large is stored in the
repository): YAML bombs, deep nesting, damaged zips, Lua that tries to run forever."""

from __future__ import annotations

import io
import json
import struct
import zipfile
from collections.abc import Callable

MANIFEST = """\
format: 1
kind: task_package
name: Line
version: 1.0.0
description: a line
roles:
  o1: {description: start}
  o2: {description: end}
vkc: {name: 'VKC_{task}', o1: o1, o2: o2, chain: cartesian, parameters: {}}
constraint_controllers:
- {name: 'CC_{task}', vkc: 'VKC_{task}', priority: 1, outputs: [x, y, z, rx, ry, rz], kp: 10.0}
"""


def billion_laughs(levels: int = 9, width: int = 9) -> str:
    """Anchors nested ``levels`` deep, each level ``width`` aliases of the one before:
    about 2 KB of text, ``width**levels`` values expanded."""
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    for level in range(1, levels):
        aliases = ", ".join([f"*l{level - 1}"] * width)
        lines.append(f"l{level}: &l{level} [{aliases}]")
    return "\n".join(lines) + "\n"


def deep_yaml(depth: int = 5000) -> str:
    """A flow sequence nested ``depth`` deep."""
    return "value: " + "[" * depth + "]" * depth + "\n"


def deep_json(depth: int = 100_000) -> str:
    """A JSON array nested ``depth`` deep."""
    return "[" * depth + "]" * depth


def package_zip(files: dict[str, str | bytes] | None = None) -> bytes:
    """A small task package zip (deflated); ``files`` replace or add entries."""
    entries: dict[str, str | bytes] = {
        "task.yaml": MANIFEST,
        "params/schema.json": json.dumps({"type": "object", "properties": {}}),
        "README.md": "a line\n" * 20,
    }
    entries.update(files or {})
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def _patch(data: bytes, signature: bytes, offset: int, fmt: str, value: int) -> bytes:
    """Set a field of the first record with ``signature`` (a local or central header)."""
    where = data.index(signature) + offset
    return data[:where] + struct.pack(fmt, value) + data[where + struct.calcsize(fmt):]


_LOCAL, _CENTRAL = b"PK\x03\x04", b"PK\x01\x02"


def _both(data: bytes, local: int, central: int, fmt: str, value: int) -> bytes:
    return _patch(_patch(data, _LOCAL, local, fmt, value), _CENTRAL, central, fmt, value)


def lying_size() -> bytes:
    """task.yaml declares 10 bytes unpacked and holds more."""
    return _both(package_zip(), 22, 24, "<I", 10)


def huge_declared_size() -> bytes:
    """task.yaml declares 4 GB unpacked."""
    return _both(package_zip(), 22, 24, "<I", 0xFFFF_FFF0)


def bad_crc() -> bytes:
    return _both(package_zip(), 14, 16, "<I", 0x1234_5678)


def corrupt_deflate() -> bytes:
    data = bytearray(package_zip({"task.yaml": MANIFEST * 5}))
    start = data.index(_LOCAL) + 30 + len("task.yaml")
    for index in range(start + 2, start + 40):
        data[index] ^= 0x5A
    return bytes(data)


def encrypted_flag() -> bytes:
    return _both(package_zip(), 6, 8, "<H", 0x1)


def unknown_method() -> bytes:
    return _both(package_zip(), 8, 10, "<H", 99)


def bad_local_header() -> bytes:
    data = package_zip()
    where = data.index(_LOCAL)
    return data[:where] + b"XX\x03\x04" + data[where + 4:]


def invalid_utf8_name() -> bytes:
    """An entry whose name is flagged UTF-8 but is not."""
    data = package_zip({"fsm/x.yaml": "a: 1\n"})
    name = b"fsm/x.yaml"
    bad = b"fsm/\xff.yaml"  # as long as the good name: offsets stay
    data = data.replace(name, bad)
    # flag bit 11 (UTF-8 names) on every record of that entry
    for signature, offset in ((_LOCAL, 6), (_CENTRAL, 8)):
        start = 0
        while (found := data.find(signature, start)) >= 0:
            name_at = found + (30 if signature == _LOCAL else 46)
            if data[name_at:name_at + len(bad)] == bad:
                flags = struct.unpack_from("<H", data, found + offset)[0] | 0x800
                data = data[:found + offset] + struct.pack("<H", flags) + data[found + offset + 2:]
            start = found + 4
    return data


#: Row 6: damaged zips, each with what it is.
DAMAGED_ZIPS: dict[str, Callable[[], bytes]] = {
    "lying size": lying_size,
    "huge declared size": huge_declared_size,
    "bad CRC": bad_crc,
    "corrupt deflate data": corrupt_deflate,
    "encrypted flag": encrypted_flag,
    "unknown compression method": unknown_method,
    "bad local header": bad_local_header,
    "invalid UTF-8 name": invalid_utf8_name,
    "YAML nested 5000 deep": lambda: package_zip({"task.yaml": MANIFEST + deep_yaml()}),
    "JSON nested 100k deep": lambda: package_zip({"params/schema.json": deep_json()}),
    "billion laughs": lambda: package_zip({"task.yaml": MANIFEST + billion_laughs()}),
    "not a zip": lambda: b"PK\x05\x06" + b"\x00" * 18,
}

#: Row 5: Lua that the instruction hook alone does not stop (or that reaches string.dump).
RUNAWAY_LUA: dict[str, str] = {
    "loop in pcall": "pcall(function() while true do end end)",
    "loop in a coroutine": "coroutine.wrap(function() while true do end end)()",
    "loop in __gc": "setmetatable({}, {__gc = function() while true do end end}) "
                    "collectgarbage = nil; local t = {} for i = 1, 1e7 do t[i % 100] = {} end",
    "loop in __tostring": "error(setmetatable({}, {__tostring = function() "
                          "while true do end end}))",
    "backtracking pattern": 'string.find(string.rep("a", 200000), string.rep("a*", 30) .. "b")',
    "200k configuration calls": "for i = 1, 200000 do addSolver('S' .. i) end",
}

#: Row 8: values that must not cross into Python.
BAD_LUA_VALUES: dict[str, str] = {
    "priority math.huge": "addConstraintController('CC', 'a', 'b', 'V', math.huge)",
    "priority 0/0": "addConstraintController('CC', 'a', 'b', 'V', 0/0)",
    "frame field a string": "local f = rtt.Variable('KDL.Frame'); f:fromtab({p={X=1}}); "
                            "f.p.X = 'far'; addRobot('Robot', f)",
    "frame field a table": "local f = rtt.Variable('KDL.Frame'); f.M.X_x = {}; "
                           "addRobot('Robot', f)",
    "NUL in a name": "addRobot('Ro\\0bot')",
}


def lua_file(body: str) -> str:
    """A configuration file whose body is on line 4."""
    return ("-- generated\nreturn rfsm.simple_state{\n  entry = function()\n"
            f"    {body}\n  end\n}}\n")
