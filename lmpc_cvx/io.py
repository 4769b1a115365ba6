"""Files the library writes and reads: JSON documents and other outputs, written atomically.

Writing
-------
Every file the library writes (``simulate --json``, ``bench --json``, ``compare --json``,
the runs, tables and figures of ``reproduce``) goes through :func:`write_atomic`:

- a symbolic link is followed: the file it points to is replaced and the link stays;
- a path that exists and is not a regular file (a directory, a device such as
  ``/dev/null``, a FIFO, a socket) is refused with
  :class:`~lmpc_cvx.errors.OutputFileError`, and so are an empty path, a path ending in
  a separator and a path under a regular file; missing parent directories are created;
- the data go to a temporary file in the target's directory, which is written, flushed
  to disk (``fsync``) and renamed over the target with :func:`os.replace`, so a reader
  sees the old or the new content, never a mix; the directory is synced after the rename;
- a new file gets the permissions ``open(path, "w")`` would give it (``0o666`` less the
  umask); a file that existed keeps its permission bits (and, where the operating system
  allows it, its owner and group);
- when anything fails or the write is interrupted (``KeyboardInterrupt`` included), the
  temporary file is removed and the previous content of the target is left intact.

The rename gives the target a new inode: other hard links to the old file keep the old
content, and extended attributes and ACL entries of the old file are not copied.

:func:`check_output_path` and :func:`check_output_dir` run the same checks without writing
anything, so that a command can refuse a bad destination before a long computation.

The JSON encoding of numbers is :mod:`lmpc_cvx.codec`'s.

Reading
-------
:func:`read_json` loads a JSON file; a file that cannot be read or is not JSON raises
:class:`~lmpc_cvx.errors.ResultFileError` naming the file.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import stat
from pathlib import Path
from typing import Any

from .codec import (  # re-exported: the encoding is part of the files' API
    DICT_TAG,
    FLOAT_TAG,
    NON_FINITE,
    decode_array,
    decode_float,
    decode_optional_float,
    decode_value,
    dumps,
    encode_array,
    encode_float,
    encode_value,
    jsonable,
)
from .errors import InvalidArgumentError, OutputFileError, ResultFileError

__all__ = [
    "DICT_TAG",
    "FLOAT_TAG",
    "NON_FINITE",
    "check_output_dir",
    "check_output_path",
    "decode_array",
    "decode_float",
    "decode_optional_float",
    "decode_value",
    "dumps",
    "encode_array",
    "encode_float",
    "encode_value",
    "jsonable",
    "read_json",
    "write_atomic",
    "write_json_atomic",
]


# --- writing ---------------------------------------------------------------------------------------
def _fspath(path: str | os.PathLike[str]) -> str:
    text = os.fspath(path)
    if not isinstance(text, str):
        raise OutputFileError(f"the output path must be text, got {text!r}")
    if text == "":
        raise OutputFileError("the output path is empty")
    if "\0" in text:
        raise OutputFileError(f"the output path {text!r} contains a NUL character")
    return text


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _target(text: str) -> Path:
    """The file that a write to ``text`` replaces: symbolic links resolved, a regular file or absent."""
    if text.endswith(os.sep) or (os.altsep is not None and text.endswith(os.altsep)):
        raise OutputFileError(f"cannot write {text!r}: the path ends with a separator, so it names a directory")
    real = os.path.realpath(text)
    try:
        mode = os.stat(real).st_mode
    except FileNotFoundError:
        return Path(real)
    except NotADirectoryError:
        return Path(real)  # a parent is a regular file: reported by _check_directory
    except OSError as exc:
        raise OutputFileError(f"cannot write {text!r}: {exc.strerror or exc}") from exc
    if not stat.S_ISREG(mode):
        kind = _kind(mode)
        what = kind if kind.startswith("not") else f"{kind}, not a regular file"
        shown = text if real == os.path.abspath(text) else f"{text} (-> {real})"
        raise OutputFileError(f"cannot write {shown!r}: it is {what}")
    return Path(real)


def _create_temp(directory: Path, name: str) -> tuple[int, Path]:
    """A new empty file next to the target, created with mode 0o666 less the umask."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
    stem = name.encode("utf-8", "surrogateescape")[:100].decode("utf-8", "ignore")  # <= 100 bytes
    for _ in range(100):
        tmp = directory / f".{stem}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name in {directory}")


def _check_directory(directory: Path, text: str) -> None:
    """The nearest existing ancestor of ``directory`` (itself included) is a directory where files can be created."""
    for candidate in (directory, *directory.parents):
        try:
            mode = os.stat(candidate).st_mode
        except (FileNotFoundError, NotADirectoryError):
            continue
        except OSError as exc:
            raise OutputFileError(f"cannot write {text!r}: {candidate}: {exc.strerror or exc}") from exc
        if not stat.S_ISDIR(mode):
            raise OutputFileError(f"cannot write {text!r}: {str(candidate)!r} is not a directory")
        try:
            fd, tmp = _create_temp(candidate, "probe")
        except OSError as exc:
            raise OutputFileError(
                f"cannot write {text!r}: no file can be created in {str(candidate)!r}: {exc.strerror or exc}"
            ) from exc
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        return
    raise OutputFileError(f"cannot write {text!r}: none of its parent directories exists")  # pragma: no cover


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """Check, without writing anything, that :func:`write_atomic` can write ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The file to be written.

    Returns
    -------
    Path
        The file that will be replaced or created (symbolic links resolved).

    Raises
    ------
    OutputFileError
        If the path is empty, ends with a separator, names an existing file that is not a
        regular file (directory, device, FIFO, socket), lies under a regular file, or lies
        in a directory where no file can be created.
    """
    text = _fspath(path)
    target = _target(text)
    _check_directory(target.parent, text)
    return target


def check_output_dir(path: str | os.PathLike[str]) -> Path:
    """Check, without writing anything, that files can be written into the directory ``path``.

    The directory need not exist yet: then its nearest existing ancestor must be a
    directory where files can be created.

    Parameters
    ----------
    path : str or os.PathLike
        The output directory.

    Returns
    -------
    Path
        The directory, symbolic links resolved.

    Raises
    ------
    OutputFileError
        If the path is empty, exists and is not a directory, lies under a regular file, or
        no file can be created there.
    """
    text = _fspath(path)
    real = Path(os.path.realpath(text))
    try:
        mode = os.stat(real).st_mode
    except (FileNotFoundError, NotADirectoryError):
        mode = None
    except OSError as exc:
        raise OutputFileError(f"cannot write into {text!r}: {exc.strerror or exc}") from exc
    if mode is not None and not stat.S_ISDIR(mode):
        kind = "a regular file" if stat.S_ISREG(mode) else _kind(mode)
        raise OutputFileError(f"cannot write into {text!r}: it is {kind}, not a directory")
    _check_directory(real, text)
    return real


def _copy_owner(fd: int, old: os.stat_result) -> None:
    """Give the new file the owner and group of the file it replaces, where permitted."""
    new = os.fstat(fd)
    if (new.st_uid, new.st_gid) != (old.st_uid, old.st_gid) and hasattr(os, "fchown"):
        with contextlib.suppress(OSError):
            os.fchown(fd, old.st_uid, old.st_gid)


def _fsync_directory(directory: Path) -> None:
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)
    try:
        fd = os.open(directory, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Replace the file ``path`` by ``data`` atomically (see the module documentation).

    Parameters
    ----------
    path : str or os.PathLike
        The file; a symbolic link is followed, missing parent directories are created.
    data : bytes or str
        The new content; text is encoded as UTF-8.

    Returns
    -------
    Path
        ``path`` as given.

    Raises
    ------
    OutputFileError
        If ``path`` cannot be written (see :func:`check_output_path`) or the operating
        system refuses the write (disk full, permission, ...). The previous content is intact.
    """
    if isinstance(data, str):
        payload = data.encode("utf-8")
    elif isinstance(data, (bytes, bytearray, memoryview)):
        payload = bytes(data)
    else:
        raise InvalidArgumentError(f"data must be text or bytes, got {type(data).__name__}")
    text = _fspath(path)
    target = _target(text)
    directory = target.parent
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _check_directory(directory, text)  # names the ancestor that is in the way
        raise OutputFileError(
            f"cannot write {text!r}: cannot create the directory {str(directory)!r}: {exc.strerror or exc}"
        ) from exc
    try:
        old: os.stat_result | None = os.stat(target)
    except OSError:
        old = None
    if old is not None and not stat.S_ISREG(old.st_mode):  # appeared since _target
        raise OutputFileError(f"cannot write {text!r}: it is {_kind(old.st_mode)}")
    try:
        fd, tmp = _create_temp(directory, target.name)
    except OSError as exc:
        raise OutputFileError(f"cannot write {text!r}: {exc.strerror or exc}") from exc
    try:
        try:
            if old is not None:
                _copy_owner(fd, old)
                os.fchmod(fd, stat.S_IMODE(old.st_mode))
            view = memoryview(payload)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputFileError):
            raise OutputFileError(f"cannot write {text!r}: {exc.strerror or exc}") from exc
        raise
    _fsync_directory(directory)
    return Path(path)


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as standard JSON (:func:`dumps`) to ``path`` with :func:`write_atomic`.

    ``data`` is serialized before the file system is touched, so an object JSON cannot
    represent raises :class:`TypeError` and leaves no trace.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    data : Any
        A JSON-ready object; NumPy values and non-finite floats are converted by :func:`jsonable`.

    Returns
    -------
    Path
        ``path`` as given.
    """
    return write_atomic(path, dumps(data))


# --- reading ---------------------------------------------------------------------------------------
def read_json(path: str | os.PathLike[str]) -> Any:
    """The JSON document in the file ``path``.

    Bare ``NaN``/``Infinity`` tokens (which the library never writes) are accepted.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    Any
        The parsed document.

    Raises
    ------
    ResultFileError
        If the file cannot be read, is not UTF-8 text or is not JSON (truncated, corrupt).
    """
    shown = os.fspath(path)
    if os.path.exists(path) and not os.path.isfile(path):  # a FIFO or a device would block or never end
        raise ResultFileError("cannot read the file: not a regular file", path=str(shown))
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise ResultFileError(f"cannot read the file: {exc.strerror or exc}", path=str(shown)) from exc
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ResultFileError(f"not UTF-8 text: {exc}", path=str(shown)) from exc
    except json.JSONDecodeError as exc:
        what = "empty" if not raw.strip() else "not valid JSON (truncated or corrupt)"
        raise ResultFileError(f"{what}: {exc}", path=str(shown)) from exc
    except RecursionError as exc:
        raise ResultFileError("not a usable JSON document: nested too deeply", path=str(shown)) from exc
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit
        raise ResultFileError(f"not a usable JSON document: {exc}", path=str(shown)) from exc
