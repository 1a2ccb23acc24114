"""The errors a user causes: every one is a HilError, which the command line reports in one line with exit 2.

Anything else that escapes is a bug in hil-bench and ends with a traceback (exit 1).
"""

from __future__ import annotations


class HilError(Exception):
    """A user-caused error: bad input or setup. The message names the file and the key, line or frame
    (or the option, interface or channel)."""


class UsageError(HilError, ValueError):
    """A command-line value that cannot be used (the option is named in the message)."""


class ConfigError(HilError, ValueError):
    """A configuration value is missing, unknown, of the wrong type or non-physical."""


class DbcError(HilError, ValueError):
    """A DBC file that cannot be used: missing, unreadable, or without what the bench needs."""
