"""The errors a user causes: every one is a HilError, which the command line reports in one line with exit 2.

Anything else that escapes is a bug in hil-bench and ends with a traceback (exit 1).
"""

from __future__ import annotations

import os
import reprlib

EXCERPT_CHARS = 60  # of a file's content in a message: enough to recognise the line, never a screenful


class HilError(Exception):
    """A user-caused error: bad input or setup. The message names the file and the key, line or frame
    (or the option, interface or channel)."""


class UsageError(HilError, ValueError):
    """A command-line value that cannot be used (the option is named in the message)."""


class ConfigError(HilError, ValueError):
    """A configuration value is missing, unknown, of the wrong type or non-physical."""


class DbcError(HilError, ValueError):
    """A DBC file that cannot be used: missing, unreadable, or without what the bench needs."""


def _escape(ch: str) -> str:
    if ch == "'":
        return "\\'"
    if ch == "\\":
        return "\\\\"
    if "\udc80" <= ch <= "\udcff":  # a byte that is not UTF-8 (surrogateescape): shown as the byte
        return f"\\x{ord(ch) - 0xDC00:02x}"
    return ch if ch.isprintable() else repr(ch)[1:-1]  # \n, \x1b, \u202e: what repr shows


def excerpt(content: str | bytes | bytearray, limit: int = EXCERPT_CHARS) -> str:
    """A file's content as an error message may show it: quoted, every control or non-printable
    character escaped (as repr does), at most `limit` characters between the quotes, then "...".
    A terminal never gets a raw byte of a file, and a binary file never fills the screen."""
    if isinstance(content, (bytes, bytearray)):
        # bytes that are not UTF-8 are shown as \xNN; only the head is decoded
        content = bytes(content[: limit * 4]).decode("utf-8", "surrogateescape")
    out: list[str] = []
    used = 0
    for ch in content:
        piece = _escape(ch)
        if used + len(piece) > limit:
            return "'" + "".join(out) + "'..."
        out.append(piece)
        used += len(piece)
    return "'" + "".join(out) + "'"


def one_line(message: object, limit: int | None = None) -> str:
    """A message (or a path, a name) as one terminal line: control and non-printable characters escaped,
    the rest as it is (a path or name from a file or the command line may hold a newline or an escape
    sequence); longer than `limit`, cut there and ended with "..."."""
    text = str(message)
    if limit is not None and len(text) > limit:
        text = text[:limit]
    else:
        limit = None
    out = "".join(ch if ch.isprintable() else _escape(ch) if ch not in "'\\" else ch for ch in text)
    return out if limit is None else out + "..."


def _short_repr() -> reprlib.Repr:
    r = reprlib.Repr()
    r.maxstring = r.maxother = EXCERPT_CHARS
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = 6
    r.maxlevel = 3
    return r


_REPR = _short_repr()


def shown(value: object) -> str:
    """A value read from a file as a message may show it (instead of {value!r}): a string as excerpt()
    shows it, anything else as a repr bounded in length and depth however large the value (YAML
    aliases can make a small file's value enormous)."""
    if isinstance(value, (str, bytes, bytearray)):
        return excerpt(value)
    return one_line(_REPR.repr(value), 2 * EXCERPT_CHARS)


PATH_CHARS = 240  # a path from a file, in a message: longer ones are not a real file's anyway


def is_file(path: str | os.PathLike[str]) -> bool:
    """Whether a path a user gave names a file; False, not an exception, for a name the system refuses
    (too long, a NUL byte in it), so the caller's error names the path as for any missing file."""
    try:
        return os.path.isfile(path)
    except (OSError, ValueError):
        return False
