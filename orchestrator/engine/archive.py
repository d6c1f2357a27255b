"""The FMU archive checked before anything of it is loaded: no entry may escape the extraction folder or be
a link, the CRCs must hold, and it must be an FMI 2.0 Co-Simulation FMU with a binary for this platform.
``check_archive`` returns its model description (cached per path, size and modification time)."""

from __future__ import annotations

import functools
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree

from fmpy import platform, read_model_description, sharedLibraryExtension

from .errors import FmuRefused


def check_archive(path: Path):
    """See ``_check_archive``; cached per file path, size and modification time."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return _check_archive(path)
    return _check_archive_cached(str(path), st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=256)
def _check_archive_cached(path: str, size: int, mtime: int):
    return _check_archive(Path(path))


def _check_archive(path: Path):
    """Refuse an FMU archive before loading it; return its model description.

    Raises
    ------
    FmuRefused
        The file is missing, not a zip, has a damaged entry (CRC), has an entry that escapes the extraction
        folder (absolute path, ``..``, symbolic link), or is not an FMI 2.0 Co-Simulation FMU with a binary
        for this platform.
    """
    path = Path(path)
    if not path.is_file():
        raise FmuRefused(f"{path}: no such FMU file")
    names = _checked_entries(path)
    if "modelDescription.xml" not in names:
        raise FmuRefused(f"{path}: not an FMU (no modelDescription.xml)")
    _check_fmi_kind(path)
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises plain exceptions for malformed XML
        raise FmuRefused(f"{path}: unreadable modelDescription.xml: {exc}") from exc
    if md.fmiVersion != "2.0":
        raise FmuRefused(f"{path}: FMI version {md.fmiVersion!r}; only FMI 2.0 is supported")
    if md.coSimulation is None:
        raise FmuRefused(f"{path}: not a Co-Simulation FMU (only FMI 2.0 CS is supported)")
    binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    if binary not in names:
        raise FmuRefused(f"{path}: no binary {binary} for this platform")
    return md


def _checked_entries(path: Path) -> set[str]:
    """The archive's entry names, once none escapes the extraction folder or is a link and every CRC holds."""
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                name = info.filename
                parts = PurePosixPath(name.replace("\\", "/")).parts
                if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":") or ".." in parts:
                    raise FmuRefused(f"{path}: entry {name!r} escapes the extraction folder; refused")
                if (info.external_attr >> 16) & 0o170000 == 0o120000:
                    raise FmuRefused(f"{path}: entry {name!r} is a symbolic link; refused")
            names = set(zf.namelist())
            try:
                damaged = zf.testzip()  # every entry's CRC-32 (cached per file size and mtime)
            except (
                zipfile.BadZipFile,
                zlib.error,
                EOFError,
                OSError,
                RuntimeError,
                NotImplementedError,
            ) as exc:
                damaged = f"? ({exc})"
            if damaged is not None:
                raise FmuRefused(f"{path}: entry {damaged!r} is damaged (its CRC-32 check fails); refused")
    except zipfile.BadZipFile as exc:
        raise FmuRefused(f"{path}: not an FMU (not a zip archive: {exc})") from exc
    return names


def _check_fmi_kind(path: Path) -> None:
    """Refuse, from the raw XML (before fmpy reads it), a model description that is not FMI 2.0 Co-Simulation."""
    try:
        with zipfile.ZipFile(path) as zf:
            root = ElementTree.fromstring(zf.read("modelDescription.xml"))
    except ElementTree.ParseError as exc:
        raise FmuRefused(f"{path}: modelDescription.xml is not well-formed XML: {exc}") from exc
    version = root.get("fmiVersion")
    if version != "2.0":
        raise FmuRefused(f"{path}: FMI version {version!r}; only FMI 2.0 is supported")
    if root.find("CoSimulation") is None:
        raise FmuRefused(f"{path}: not a Co-Simulation FMU (only FMI 2.0 CS is supported)")
