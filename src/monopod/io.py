"""Files: atomic writes with the usual permissions, output places checked before the work,
and what an input file is when it is not what was expected.

Every file monopod writes goes through `atomic_write`: a temporary file in the target folder,
renamed over the target when complete, so a reader never sees half a file. The temporary file
is made by `mkstemp`, which creates it private (0600); `atomic_write` gives the result the mode
an ordinary `open(path, "w")` would (0666 minus the umask), or keeps the mode of the file it
replaces.

`check_output_file` / `check_output_dir` are called by the command line before a long
computation starts: they reject an output place that cannot be written (an existing folder
where a file goes, a path under a file, a read-only or virtual file system such as /proc)
with one `ParameterError` naming the option, and leave nothing behind on disk.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from .errors import ParameterError

__all__ = [
    "atomic_write",
    "check_output_dir",
    "check_output_file",
    "default_file_mode",
    "describe_file",
]


def _umask() -> int:
    """The process umask, read without changing it where the OS allows."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)  # portable fallback: set and restore (not thread-safe, rarely used)
    os.umask(old)
    return old


def default_file_mode() -> int:
    """The mode `open(path, "w")` gives a new file: 0666 minus the umask."""
    return 0o666 & ~_umask()


def atomic_write(path: str | os.PathLike, write: Callable[[str], object]) -> Path:
    """Write `path` through a temporary file in its folder, then rename: never half a file.

    `write(tmp)` receives the temporary path (str) and must write the whole file there. The
    folder is created if missing. The new file gets the usual permissions (0666 minus the
    umask), or the mode of the file it replaces.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        mode = default_file_mode()
    # keep the suffix last: writers that pick the format from the name (PIL) still work
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}",
                               dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:  # durable before the rename makes it visible
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


# -- output places, checked before the work -------------------------------------------------
def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_folder(option: str, path: Path, folder: Path) -> None:
    """Create and remove a file in `folder` (or in its nearest existing ancestor, where the
    missing folders would be created): the one test that is right for permissions, read-only
    mounts and virtual file systems alike. Leaves nothing behind."""
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise ParameterError(option, str(path),
                             f"cannot be created: {base} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".monopod-write-test-", dir=base)
    except OSError as exc:
        why = os.strerror(exc.errno) if exc.errno else str(exc)
        if exc.errno in (errno.EACCES, errno.EPERM):
            why = f"no write permission in {base} ({why})"
        elif exc.errno == errno.EROFS:
            why = f"{base} is on a read-only file system"
        else:
            why = f"creating a file in {base} failed ({why})"
        raise ParameterError(option, str(path), f"cannot be written: {why}") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(option: str, path: str | os.PathLike,
                      suffixes: str | Iterable[str] | None = None) -> Path:
    """Check, before the work, that the file `path` (given by `option`) can be written.

    Raises ParameterError naming `option` for a wrong suffix, an existing folder at `path`, a
    parent that is a file, or a place that cannot be written. Creates nothing.
    """
    p = Path(path)
    allowed = () if suffixes is None else (
        (suffixes,) if isinstance(suffixes, str) else tuple(suffixes))
    ending = f" ending in {' or '.join(allowed)}" if allowed else ""
    if p.is_dir():
        raise ParameterError(option, str(path), f"is an existing folder; give a file name{ending}")
    if allowed and p.suffix.lower() not in allowed:
        raise ParameterError(option, str(path), f"must end in {' or '.join(allowed)}")
    if p.exists() and not p.is_file():
        raise ParameterError(option, str(path), "exists and is not a regular file")
    _probe_folder(option, p, p.parent)
    return p


def check_output_dir(option: str, path: str | os.PathLike, files: Iterable[str] = ()) -> Path:
    """Check, before the work, that the folder `path` can hold the named `files`.

    Raises ParameterError naming `option` for an existing file at `path`, a parent that is a
    file, a planned file name that is taken by a folder, or a place that cannot be written.
    Creates nothing.
    """
    p = Path(path)
    names = ", ".join(files)
    if p.exists() and not p.is_dir():
        raise ParameterError(option, str(path), "is an existing file; give a folder"
                             + (f" (the run writes {names} into it)" if names else ""))
    for name in files:
        if (p / name).is_dir():
            raise ParameterError(option, str(path), f"holds a folder named {name} where the "
                                 "file goes; remove it or choose another folder")
    _probe_folder(option, p, p)
    return p


# -- what a file is -------------------------------------------------------------------------
def describe_file(path: str | os.PathLike) -> str:
    """A short phrase saying what `path` holds, for messages about a file of the wrong kind:
    'missing', 'a folder', 'empty', 'a .npz archive', 'a bare .npy array', 'a text file', or
    'a binary file that is not a .npz archive'."""
    p = Path(path)
    if not p.exists():
        return "missing"
    if p.is_dir():
        return "a folder"
    try:
        with open(p, "rb") as f:
            head = f.read(512)
    except OSError as exc:
        return f"unreadable ({os.strerror(exc.errno) if exc.errno else exc})"
    if not head:
        return "empty"
    if head.startswith(b"PK\x03\x04") or head.startswith(b"PK\x05\x06"):
        return "a .npz archive"
    if head.startswith(b"\x93NUMPY"):
        return "a bare .npy array"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:  # a character cut at the end of the sample is fine
        text = head[: exc.start].decode("utf-8") if exc.start > len(head) - 4 else None
    if text is None or "\x00" in text:
        return "a binary file that is not a .npz archive"
    if text.lstrip().startswith(("{", "[")):
        return "a text file (it looks like JSON)"
    return "a text file"
