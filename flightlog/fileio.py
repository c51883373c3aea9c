"""Reading the user's files: one place for how bytes come off the disk.

* Only regular files are read. A FIFO, device or socket is refused at once (it is opened with
  ``O_NONBLOCK`` and checked with ``fstat``, so a FIFO without a writer cannot hang a read).
* A long run of ``0x00`` or ``0xFF`` bytes at the end of a file (erased flash, a preallocated
  or sparse file) is found without reading it into memory (holes are skipped with
  ``SEEK_HOLE``/``SEEK_DATA``; the rest is scanned backwards in small chunks) and left out of
  what the readers see; :class:`LogFile` reports it as one ``blank_tail`` issue.
* The DataFlash reader maps the file (no copy). A file cut while it is mapped makes a read of
  its vanished pages raise SIGBUS: every read of the mapped bytes happens in the C kernels of
  :mod:`flightlog.formats.df_walk` under a SIGBUS guard, which turns that into an ``OSError``
  and :func:`flightlog.formats.opening.read_parsed` into an
  :class:`~flightlog.errors.UnreadableLogError` (so a file still being written or rotated is
  mapped like any other: reading it into memory instead, as before the guard, cost a copy and
  bought nothing). Every read checks the size again at the end: a file that shrank is an
  :class:`~flightlog.errors.UnreadableLogError`, one that grew keeps what was read (an issue
  says so).
* :func:`file_sha256` is the content hash every part of flightlog names a log by (the
  FlightLog's ``source.sha256``, the batch store's key).
"""

from __future__ import annotations

import errno
import hashlib
import mmap
import os
import stat
from pathlib import Path

import numpy as np

from flightlog.errors import UnreadableLogError

#: bytes read per step while hashing and while scanning a blank tail
HASH_CHUNK_BYTES = 1 << 22
SCAN_CHUNK_BYTES = 1 << 20
#: a blank (0x00 / 0xFF) tail is left unread only when it is at least this long ...
MIN_BLANK_TAIL_BYTES = 1 << 16
#: ... and this many blank bytes after the last other byte are still read (a record or line may
#: end in zero bytes; the readers account for short blank runs themselves)
BLANK_TAIL_MARGIN_BYTES = 4096

_BLANK = b"\x00\xff"
_KIND_NAMES = {stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
               stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket", stat.S_IFDIR: "a directory"}


def file_sha256(path: str | os.PathLike) -> str:
    """SHA-256 of the file's bytes, as 64 hex digits (read in chunks: memory stays small)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(HASH_CHUNK_BYTES), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _not_regular(path: Path, mode: int) -> UnreadableLogError:
    what = _KIND_NAMES.get(stat.S_IFMT(mode), "not a regular file")
    if stat.S_ISDIR(mode):
        return UnreadableLogError(path, "is a directory, not a log file")
    return UnreadableLogError(path, f"is {what}, not a regular file; only regular files are read")


class LogFile:
    """An open regular file, its size and where its blank tail starts. Use as a context manager.

    Parameters
    ----------
    path : path-like
        The file.

    Raises
    ------
    flightlog.errors.UnreadableLogError
        Missing, not a regular file, not readable, or empty.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        try:
            before = os.stat(self.path)
        except FileNotFoundError:
            raise UnreadableLogError(self.path, "no such file") from None
        except OSError as exc:
            raise UnreadableLogError(self.path, f"cannot be opened ({exc.strerror or exc})") from exc
        if not stat.S_ISREG(before.st_mode):
            raise _not_regular(self.path, before.st_mode)
        try:
            self.fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        except OSError as exc:
            raise UnreadableLogError(self.path, f"cannot be opened ({exc.strerror or exc})") from exc
        st = os.fstat(self.fd)
        if not stat.S_ISREG(st.st_mode):  # replaced between stat and open
            os.close(self.fd)
            raise _not_regular(self.path, st.st_mode)
        self.size = int(st.st_size)
        self.modified_s = float(st.st_mtime)
        if self.size == 0:
            os.close(self.fd)
            raise UnreadableLogError(self.path, "is empty (0 bytes)")
        self._data_end: int | None = None

    # ----------------------------------------------------------------- context
    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def __enter__(self) -> "LogFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----------------------------------------------------------------- reading
    def head(self, n: int) -> bytes:
        """The first ``n`` bytes (fewer for a shorter file)."""
        return os.pread(self.fd, min(n, self.size), 0)

    @property
    def data_end(self) -> int:
        """Offset where a blank tail of at least :data:`MIN_BLANK_TAIL_BYTES` starts (the file
        size when there is none). Found without reading the tail into memory."""
        if self._data_end is None:
            self._data_end = _blank_tail_start(self.fd, self.size)
        return self._data_end

    def read_bytes(self) -> bytes:
        """``[0, data_end)`` as bytes, read (not mapped); a short read is an error."""
        end = self.data_end
        chunks: list[bytes] = []
        got = 0
        while got < end:
            chunk = os.pread(self.fd, min(end - got, 1 << 30), got)
            if not chunk:
                raise self._changed(got)
            chunks.append(chunk)
            got += len(chunk)
        return chunks[0] if len(chunks) == 1 else b"".join(chunks)

    def buffer(self):
        """``[0, data_end)`` as a read-only buffer: a private mapping of the file (the bytes
        read into memory where the platform has no ``MAP_PRIVATE``). Read a mapping only through
        the guarded kernels of :mod:`flightlog.formats.df_walk`; close it with :meth:`release`."""
        end = self.data_end
        if not hasattr(mmap, "MAP_PRIVATE"):  # pragma: no cover - not POSIX
            out = np.empty(end, dtype=np.uint8)
            view = memoryview(out)
            got = 0
            while got < end:
                n = os.preadv(self.fd, [view[got:]], got) if hasattr(os, "preadv") else _pread_into(self.fd, view, got)
                if n == 0:
                    raise self._changed(got)
                got += n
            return out
        # MAP_POPULATE: the kernel reads the file in at once instead of page fault by page fault
        flags = mmap.MAP_PRIVATE | getattr(mmap, "MAP_POPULATE", 0)
        return mmap.mmap(self.fd, end, flags=flags, prot=mmap.PROT_READ)

    @staticmethod
    def release(buffer) -> bool:
        """Close ``buffer`` if it is a mapping; False when a view of it is still referenced (the
        map is then released when that view is collected)."""
        if isinstance(buffer, mmap.mmap):
            try:
                buffer.close()
            except BufferError:
                return False
        return True

    # ----------------------------------------------------------------- checks
    def check_unchanged(self) -> str | None:
        """After a read: raise if the file shrank below what was read; a note if it grew."""
        now = os.fstat(self.fd).st_size
        if now < self.data_end:
            raise self._changed(now)
        if now > self.size:
            return (f"the file grew from {self.size} to {now} bytes while it was read; "
                    f"the first {self.size} bytes were read")
        return None

    def changed_now(self) -> UnreadableLogError:
        """The error for a file found changed (its size now in the message)."""
        try:
            now = os.fstat(self.fd).st_size
        except OSError:  # pragma: no cover - a closed descriptor
            now = 0
        return self._changed(now)

    def _changed(self, now: int) -> UnreadableLogError:
        return UnreadableLogError(self.path, f"changed while it was read: {self.size} bytes when opened, "
                                             f"{now} readable now")

    def blank_tail_note(self) -> tuple[int, int, str] | None:
        """(offset, length, sentence) of the blank tail left unread, or None."""
        end = self.data_end
        if end >= self.size:
            return None
        return (end, self.size - end,
                f"the last {self.size - end} bytes (from offset {end} to the end) are 0x00 / 0xFF only "
                f"(erased flash or a preallocated file); not read")


def _pread_into(fd: int, view: memoryview, offset: int) -> int:  # pragma: no cover - no preadv
    chunk = os.pread(fd, len(view) - offset, offset)
    view[offset:offset + len(chunk)] = chunk
    return len(chunk)


def _trailing_hole(fd: int, size: int) -> int:
    """Start of a hole that runs to the end of the file (``size`` when there is none)."""
    seek_hole, seek_data = getattr(os, "SEEK_HOLE", None), getattr(os, "SEEK_DATA", None)
    if seek_hole is None or seek_data is None:
        return size
    try:
        hole = os.lseek(fd, 0, seek_hole)
        while hole < size:
            try:
                data = os.lseek(fd, hole, seek_data)
            except OSError as exc:
                if exc.errno == errno.ENXIO:  # no data after this hole
                    return hole
                raise
            hole = os.lseek(fd, data, seek_hole)
    except OSError:
        return size
    return size


def _blank_tail_start(fd: int, size: int) -> int:
    """Where a blank tail of at least :data:`MIN_BLANK_TAIL_BYTES` begins (``size``: none),
    keeping :data:`BLANK_TAIL_MARGIN_BYTES` of blank bytes after the last other byte."""
    if size < MIN_BLANK_TAIL_BYTES:
        return size
    end = _trailing_hole(fd, size)
    if end == size and os.pread(fd, 1, size - 1) not in (b"\x00", b"\xff"):
        return size  # the usual file: it ends in data
    uniform = (bytes(SCAN_CHUNK_BYTES), b"\xff" * SCAN_CHUNK_BYTES)
    while end > 0:
        start = max(0, end - SCAN_CHUNK_BYTES)
        chunk = os.pread(fd, end - start, start)
        if len(chunk) != end - start:
            return size  # changed under us: let the read itself find out
        if len(chunk) == SCAN_CHUNK_BYTES and chunk in uniform:  # a memcmp: the usual tail
            end = start
            continue
        kept = len(chunk.rstrip(_BLANK))
        if kept:
            end = start + kept
            break
        end = start
    cut = end + BLANK_TAIL_MARGIN_BYTES
    return cut if size - cut >= MIN_BLANK_TAIL_BYTES else size
