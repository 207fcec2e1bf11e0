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

from ..model.errors import SsstackError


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


# -- reading ---------------------------------------------------------------------------------

class InputFileError(SsstackError, ValueError):
    """An input file cannot be read or is not of the expected form."""


def read_text(path, what: str = "file") -> str:
    """The text of ``path`` (UTF-8; a byte-order mark is dropped); errors name the path."""
    try:
        return Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{path}: not UTF-8 text (byte {exc.start}); expected a {what}") from None
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read: {_reason(exc)}") from None


def parse_toml(text: str, source: str) -> dict:
    """Parse TOML ``text`` (a leading byte-order mark is allowed). Errors, including nesting too
    deep to parse, are :class:`InputFileError` naming ``source``; the message after
    ``"{source}: "`` is in ``exc.detail``."""
    import tomllib

    try:
        return tomllib.loads(text[1:] if text.startswith("\ufeff") else text)
    except tomllib.TOMLDecodeError as exc:
        detail = f"not valid TOML: {exc}"
    except RecursionError:
        detail = "not readable TOML: arrays or inline tables are nested too deeply"
    err = InputFileError(f"{source}: {detail}")
    err.detail = detail
    raise err


def read_toml(path, what: str = "TOML file") -> dict:
    """Read and parse the TOML file ``path``; errors name the path."""
    return parse_toml(read_text(path, what), str(path))


def read_csv_rows(path, required=(), *, source: str | None = None, text: str | None = None):
    """Read a CSV table with a header line; lines starting with ``#`` are comments, blank lines
    are skipped and a byte-order mark is dropped.

    Parameters
    ----------
    path : path-like
        The file (read unless ``text`` is given).
    required : iterable of str
        Columns the header must have (else an error listing the header).
    source : str, optional
        Name used in errors (default: ``path``).

    Returns
    -------
    columns : list of str
        The header's column names (stripped).
    rows : list of (int, dict)
        Per data row, its line number in the file and ``{column: text}``. A row with more or
        fewer fields than the header is an :class:`InputFileError` naming the file and line.
    """
    import csv

    src = str(path) if source is None else source
    if text is None:
        text = read_text(path, "CSV file")
    elif text.startswith("\ufeff"):
        text = text[1:]
    lines = ["" if ln.lstrip().startswith("#") else ln for ln in text.splitlines()]
    reader = csv.reader(lines)
    try:
        header = next(r for r in reader if r)
    except StopIteration:
        raise InputFileError(f"{src}: empty (expected a header line"
                             + (f" {','.join(required)})" if required else ")")) from None
    except csv.Error as exc:
        raise InputFileError(f"{src}: line {reader.line_num}: not valid CSV ({exc})") from None
    cols = [c.strip() for c in header]
    missing = [c for c in required if c not in cols]
    if missing:
        raise InputFileError(f"{src}: expected the columns {','.join(required)}; got {','.join(cols)}")
    rows = []
    try:
        for r in reader:
            if not r or (len(r) == 1 and not r[0].strip()):        # a blank line
                continue
            if len(r) != len(cols):
                raise InputFileError(f"{src}: line {reader.line_num}: {len(r)} fields, but the header has "
                                     f"{len(cols)} ({','.join(cols)})")
            rows.append((reader.line_num, dict(zip(cols, r))))
    except csv.Error as exc:
        raise InputFileError(f"{src}: line {reader.line_num}: not valid CSV ({exc})") from None
    return cols, rows
