"""``build``: the FMUs, pythonfmu or native, and what they lack (``BuildResult.warnings``)."""

from __future__ import annotations

import shutil
from pathlib import Path

from .orchestrator.engine.runfolder import check_writable


def build(out=None, *, native: bool = False, strict: bool = False) -> list[Path]:
    """Build the FMUs and return their paths.

    Parameters
    ----------
    out : str or os.PathLike, optional
        The folder to write (default ``fmus/build/``, with ``native`` ``fmus/build/native/``).
    native : bool
        The native C FMUs (no Python at run time; linux64 and, with mingw-w64, win64 binaries, and
        ``sources/``) instead of the pythonfmu ones.
    strict : bool
        Fail (``BuildError``) where a binary cannot be built: the compiled kernels of the pythonfmu FMUs,
        or the win64 binaries of the native ones. Without it the FMUs are written all the same, and a
        warning on stderr (and, for the native ones, ``.warnings``) says what is missing.

    Returns
    -------
    list of pathlib.Path
        The FMUs written; ``.warnings`` lists what they lack.
    """
    from .fmus.numerics import native as kernels  # lazy: the builders (numpy among them) load only to build
    from .fmus.wrappers import builder, native_build  # lazy: as above

    if native:
        out = Path(out).resolve() if out else native_build.DEFAULT_OUT
        check_writable(out, "--out", folder=True)
        try:
            built = native_build.build(out, win64=True if strict else None)
        except native_build.NativeBuildError as exc:
            raise BuildError(str(exc)) from exc
        paths = BuildResult(path for path, _ in built)
        paths.platforms = {path: platforms for path, platforms in built}
        if any("win64" not in platforms for _, platforms in built):
            paths.warnings.append(
                f"no win64 binaries: {native_build.MINGW} is not on PATH (Debian: apt-get install "
                "gcc-mingw-w64-x86-64); the FMUs' sources/ still build on Windows"
            )
        return paths
    out = Path(out).resolve() if out else builder.DEFAULT_OUT
    check_writable(out, "--out", folder=True)
    if strict:
        try:
            kernels.bundle_files()  # what the FMUs would bundle: a library compiled here and verified
        except kernels.KernelError as exc:
            raise BuildError(f"--strict: the compiled kernels cannot be built: {exc}") from exc
    paths = BuildResult(builder.build(out))  # without kernels it warns on stderr itself
    if shutil.which(kernels.MINGW) is None:
        paths.warnings.append(
            f"no win64 kernels in the FMUs: {kernels.MINGW} is not on PATH (Debian: apt-get install "
            "gcc-mingw-w64-x86-64); on Windows they compute in Python, with the same results, slower"
        )
    return paths


class BuildResult(list):
    """The FMUs ``build`` wrote (a list of paths), with ``warnings`` about what they lack."""

    def __init__(self, paths=()):
        super().__init__(paths)
        self.warnings: list[str] = []
        self.platforms: dict = {}


class BuildError(RuntimeError):
    """An FMU could not be built as asked (``strict``, or a compiler that failed); a failure of pythonfmu's
    builder itself is ``fmus.wrappers.builder.BuildFailed``."""
