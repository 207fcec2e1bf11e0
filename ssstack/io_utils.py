"""Writing outputs safely: whole files, never a partial one, never anything but our own.

Every output file is written to a temporary file beside it and moved onto its name
(``os.replace``) only when complete, so a failed or interrupted write leaves the old file (or
nothing) and never a partial file. An output directory is created if missing and is otherwise
left as it is: ssstack replaces only the files it writes (by name) and never removes anything.
Errors name the user's path, never the temporary file.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import SsstackError


class OutputError(SsstackError):
    """An output file or directory cannot be written."""


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def check_directory(path) -> Path:
    """Refuse (:class:`OutputError`) an output directory that exists as something else, or whose
    nearest existing ancestor is not a directory; return it as a ``Path``. Creates nothing:
    call before a long computation, then :func:`ensure_directory` to write."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: exists and is not a directory (an output directory was expected)")
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{path}: {parent} is not a directory")
            break
    return path


def ensure_directory(path) -> Path:
    """Create the output directory ``path`` (and its parents) if missing; return it.

    An existing directory is used as it is (nothing in it is removed). A regular file, or
    anything else that is not a directory, is refused with :class:`OutputError`.
    """
    path = check_directory(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path}: cannot create the output directory: {_reason(exc)}") from None
    return path


def _final_mode(path: Path) -> int:
    """The permission bits the output should get: those of the file it replaces, else 0o666 & ~umask."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (same suffix); move it onto ``path`` on success.

    For writers that need a file name (``np.savez``, matplotlib animations). On failure the
    temporary file is removed and ``path`` is left as it was. An ``OSError`` raised on the
    temporary file becomes an :class:`OutputError` naming ``path``.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a directory (an output file was expected)")
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{path}: {parent} is not a directory")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=parent)
        os.close(fd)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {_reason(exc)}") from None
    try:
        yield Path(tmp)
        os.chmod(tmp, _final_mode(path))
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        if exc.filename in (None, tmp, str(path)) or exc.filename2 in (tmp, str(path)):
            raise OutputError(f"{path}: cannot write: {_reason(exc)}") from None
        raise
    except BaseException:
        _remove(tmp)
        raise


def _remove(tmp) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


@contextmanager
def atomic_write(path, mode: str = "w", **kwargs):
    """Open a temporary file beside ``path`` (``open`` arguments ``mode``, ``kwargs``); move it
    onto ``path`` only on success. Errors name ``path``."""
    with atomic_path(path) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    with atomic_write(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_write(path, encoding="utf-8") as fh:
        fh.write(text)
    return Path(path)


def save_figure(fig, path, **kwargs) -> Path:
    """``fig.savefig`` to ``path`` atomically (format from the suffix); return the path."""
    import io

    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", **kwargs)
    return write_bytes(path, buf.getvalue())


def save_npz(obj, path) -> Path:
    """``obj.to_npz`` to ``path`` atomically (for systems whose writer takes a file name)."""
    with atomic_path(path) as tmp:
        obj.to_npz(tmp)
    return Path(path)
