"""Exception hierarchy of flightlog.

Every exception raised on purpose by the library derives from :class:`FlightLogError`
and from a builtin, so callers can catch either naturally. Each message names the
file (where there is one) and the problem in one line: the CLI prints ``str(exc)``.

::

    FlightLogError
    ├── UnreadableLogError (OSError)        the input cannot be read as a log at all
    │   ├── UnknownFormatError (ValueError)  its bytes are no supported log format
    │   └── CorruptLogError (ValueError)     a log, damaged beyond recovery
    ├── MissingMessageError (KeyError)       an analysis needs messages the log lacks
    ├── UsageError (ValueError)              a malformed argument
    ├── WriteError (ValueError)              frames that cannot be written as a log
    └── StoreError (RuntimeError)            the batch result database cannot be used
        └── StoreVersionError                written by a newer flightlog

:class:`UnitsWarning` (a ``UserWarning``) says a value's unit cannot be known.
``except UnreadableLogError`` catches every input that cannot be read (one ``except OSError``
too); ``except ValueError`` catches the two whose bytes, not the file system, are the problem.
Every class pickles (errors cross process boundaries in a batch).
"""

from __future__ import annotations


class FlightLogError(Exception):
    """Base class of every error flightlog raises on purpose."""


class UnreadableLogError(FlightLogError, OSError):
    """The input cannot be read as a log at all (missing, not a regular file, empty, changed
    while it was read, not a log)."""

    def __init__(self, path: object, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __str__(self) -> str:  # OSError would otherwise format its own way
        return f"{self.path}: {self.problem}"

    def __reduce__(self):
        return (self.__class__, (self.path, self.problem), dict(self.__dict__))


class UnknownFormatError(UnreadableLogError, ValueError):
    """The file's first bytes match none of the supported log formats."""


class CorruptLogError(UnreadableLogError, ValueError):
    """A log of a known format that is damaged beyond what the reader can recover: not a
    single record of it can be read.

    Damage that can be recovered never raises: it becomes a :class:`~flightlog.log.ParseIssue`.

    Attributes
    ----------
    offset : int or None
        Byte offset where the damage starts, when it is located.
    msg_type : str or None
        The message type concerned, when there is one.
    """

    def __init__(self, path: object, problem: str, *, offset: int | None = None,
                 msg_type: str | None = None):
        super().__init__(path, problem)
        self.offset = offset
        self.msg_type = msg_type


class MissingMessageError(FlightLogError, KeyError):
    """An analysis needs messages that the log does not contain."""

    def __init__(self, needed: object, available: object, what: str = ""):
        self.needed = sorted(needed) if not isinstance(needed, str) else [needed]
        self.available = sorted(available)
        self.what = what
        super().__init__(str(self))

    def __str__(self) -> str:
        lead = f"{self.what}: " if self.what else ""
        return (
            f"{lead}needs {', '.join(self.needed) or 'nothing'}; "
            f"the log has {', '.join(self.available) or 'no messages'}"
        )

    def __reduce__(self):
        return (self.__class__, (self.needed, self.available, self.what))


class UsageError(FlightLogError, ValueError):
    """A command-line or API argument is malformed (the CLI exits with 2)."""


class WriteError(FlightLogError, ValueError):
    """Frames cannot be written as a log (bad format, value out of range, a frame the format
    cannot hold); raised before anything is written."""


class StoreError(FlightLogError, RuntimeError):
    """The result database cannot be used (locked beyond the timeout, not a database)."""


class StoreVersionError(StoreError):
    """The database was written by a newer flightlog whose schema this version does not know."""


class UnitsWarning(UserWarning):
    """A value's unit cannot be known (no FMTU/MULT in the log and no per-generation table
    entry): the value is returned as logged, and this warning says so."""
