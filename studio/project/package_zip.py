"""Task package zips read safely and written reproducibly.

Every zip is checked before anything is written: no absolute paths, no ``..``, no links,
no duplicate or encrypted entries, only the files of the layout, at most
:data:`~studio.project.package_format.MAX_ENTRIES` entries and
:data:`~studio.project.package_format.MAX_UNPACKED_BYTES` unpacked (counted as the
decompressor produces them: a zip's declared sizes may lie). Written zips have sorted
entries and fixed timestamps, so the same task gives the same bytes.
"""

from __future__ import annotations

import io
import lzma
import re
import shutil
import stat
import struct
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path, PurePosixPath

from studio.project.files import atomic_write_bytes
from studio.project.package_format import (
    MANIFEST,
    MAX_ENTRIES,
    MAX_UNPACKED_BYTES,
    README,
    PackageError,
)

_ALLOWED_SUFFIXES = {".yaml", ".yml", ".json", ".md", ".txt"}


# ========================================================================== safe reading
def _check_entry_name(name: str) -> str:
    """The normalised name of a zip entry, or a PackageError saying why it is refused."""
    if "\\" in name or "\x00" in name:
        raise PackageError(f"entry {name!r}: backslashes and NUL bytes are not allowed in names")
    if name.startswith("/") or re.match(r"^[A-Za-z]:", name):
        raise PackageError(f"entry {name!r}: absolute paths are not allowed")
    parts = PurePosixPath(name).parts
    if ".." in parts:
        raise PackageError(f"entry {name!r}: path traversal ('..') is not allowed")
    return "/".join(p for p in parts if p not in ("", "."))


def _is_link(info: zipfile.ZipInfo) -> bool:
    mode = info.external_attr >> 16
    return stat.S_ISLNK(mode)


#: Everything the zip reader raises on a damaged or hostile archive (bad CRC, corrupt
#: deflate data, an unknown compression method, an encrypted entry, a lying size, a bad
#: local header, an undecodable name): all become "not a readable task package".
ZIP_ERRORS: tuple[type[BaseException], ...] = (
    zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, OSError, RuntimeError,
    NotImplementedError, ValueError, struct.error, UnicodeDecodeError, OverflowError,
)
_CHUNK = 64 * 1024


def _unreadable(where: object, error: BaseException) -> PackageError:
    reason = " ".join(str(error).split())[:200] or type(error).__name__
    return PackageError(f"{where}: not a readable task package: {reason}")


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, budget: int) -> bytes:
    """One member's bytes, read in chunks and stopped once more than ``budget`` bytes came
    out (the declared size may lie; this counts what the decompressor really produces)."""
    chunks: list[bytes] = []
    produced = 0
    with archive.open(info) as stream:
        while True:
            chunk = stream.read(_CHUNK)
            if not chunk:
                break
            produced += len(chunk)
            if produced > budget:
                raise PackageError(f"more than {MAX_UNPACKED_BYTES // (1024 * 1024)} MB unpacked")
            chunks.append(chunk)
    return b"".join(chunks)


def read_zip(path: Path | io.BytesIO, where: str | None = None) -> dict[str, bytes]:
    """The files of a package zip, after every safety check (nothing is written).

    Members are read one by one, in chunks, counting the bytes actually unpacked against
    :data:`MAX_UNPACKED_BYTES` (the sizes a zip declares are checked first, but may lie).

    Raises:
        PackageError: not a zip, a damaged one ("not a readable task package: …"), or a
            rule is broken (the message says which and where).
    """
    shown = where or str(path)
    try:
        archive = zipfile.ZipFile(path)
    except ZIP_ERRORS as error:
        raise PackageError(f"{shown}: not a readable zip file: {error}") from None
    try:
        with archive:
            return _read_checked(archive, shown)
    except PackageError as error:
        message = str(error)
        shown_message = message if message.startswith(shown) else f"{shown}: {message}"
        raise PackageError(shown_message) from None
    except ZIP_ERRORS as error:
        raise _unreadable(shown, error) from None


def _read_checked(archive: zipfile.ZipFile, where: str) -> dict[str, bytes]:
    infos = archive.infolist()
    if len(infos) > MAX_ENTRIES:
        raise PackageError(f"{len(infos)} entries; a package may hold at most {MAX_ENTRIES}")
    seen: set[str] = set()
    declared = 0
    for info in infos:
        name = _check_entry_name(info.filename)
        if _is_link(info):
            raise PackageError(f"entry {info.filename!r}: links are not allowed")
        if name in seen or (name + "/") in seen:
            raise PackageError(f"entry {info.filename!r}: duplicate entry")
        seen.add(name + "/" if info.is_dir() else name)
        declared += info.file_size
        if declared > MAX_UNPACKED_BYTES:
            raise PackageError(f"more than {MAX_UNPACKED_BYTES // (1024 * 1024)} MB unpacked")
        if info.flag_bits & 0x1:
            raise PackageError(f"entry {info.filename!r}: encrypted entries are not allowed")
    files: dict[str, bytes] = {}
    total = 0
    for info in infos:
        if info.is_dir():
            continue
        name = _check_entry_name(info.filename)
        _check_layout(name)
        data = _read_member(archive, info, MAX_UNPACKED_BYTES - total)
        total += len(data)
        files[name] = data
    return files


def _check_layout(name: str) -> None:
    """Only the files of the layout: task.yaml, README.md, params/*, fsm/* (data files)."""
    if name in (MANIFEST, README):
        return
    parts = name.split("/")
    if (
        len(parts) == 2
        and parts[0] in ("params", "fsm")
        and PurePosixPath(name).suffix.lower() in _ALLOWED_SUFFIXES
    ):
        return
    raise PackageError(
        f"entry {name!r}: not part of a task package (task.yaml, README.md, params/*, fsm/*"
        f" with {', '.join(sorted(_ALLOWED_SUFFIXES))} files)"
    )


# ================================================================================ writing
def write_zip(path: Path, files: Mapping[str, bytes]) -> None:
    """Write a package zip (fixed timestamps, sorted: the same task gives the same bytes)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, files[name])
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buffer.getvalue(), backup=False)


def unpack(files: Mapping[str, bytes], folder: Path) -> None:
    """Write checked package files into a new ``folder`` (replacing an old one)."""
    temporary = folder.with_name(f".{folder.name}.importing")
    if temporary.exists():
        shutil.rmtree(temporary)
    for name, data in files.items():
        target = temporary / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old")
        if old.exists():
            shutil.rmtree(old)
        folder.rename(old)
        temporary.rename(folder)
        shutil.rmtree(old)
    else:
        folder.parent.mkdir(parents=True, exist_ok=True)
        temporary.rename(folder)
