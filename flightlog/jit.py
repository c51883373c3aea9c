"""numba-compiled kernels that work for any user: machine code cached per user, or not at all.

``from flightlog.jit import njit`` replaces ``from numba import njit``; ``@njit(cache=True)``
then caches the machine code in a directory chosen here instead of numba's default chain (the
package's own ``__pycache__``, then ``~/.cache/numba``), because:

* the package folder is the wrong place: installed by one user and run by another it is not
  writable, and a cache there is shared between users;
* with a read-only home as well (a fresh container, a service account) numba has no place left
  and raises ``cannot cache function ...: no locator available`` when a module is imported;
* numba invalidates a cached function only when *its own* source file changes, not when a
  kernel it calls from another module does.

The directory (:func:`cache_root`) is, in order: ``$NUMBA_CACHE_DIR`` when the user set it
(numba's own setting, honoured as is); ``$XDG_CACHE_HOME/flightlog/numba`` or
``~/.cache/flightlog/numba``; ``<temp dir>/flightlog-<uid>/numba`` (created private, used only
when it is a real directory owned by this user). Under it, each set of kernel sources gets its
own folder named by the hash of every flightlog source file that compiles kernels and of the
package modules they import from (whose constants a kernel freezes), so a change to any of them
recompiles all kernels; folders no process used for 30 days are removed. When no
directory is writable the kernels are compiled in memory (slower start, same results): a cache
is never needed for correctness.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import logging
import os
import re
import shutil
import stat
import tempfile
import threading
import time
from pathlib import Path

logger = logging.getLogger(__name__)

#: the packages whose modules may compile kernels with this module (their folders are found
#: without importing them: ``flightlog.evaluation`` and ``flightlog.replay`` sit above this layer)
KERNEL_PACKAGES = ("flightlog", "flightlog.evaluation", "flightlog.replay")
_MARKER = b"flightlog.jit import njit"
_lock = threading.Lock()


def _package_dirs_of(name: str) -> list[Path]:
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):  # pragma: no cover - a partial install
        spec = None
    return [Path(location).resolve() for location in ((spec.submodule_search_locations or []) if spec else [])]


_IMPORT = re.compile(rb"^\s*(?:from\s+(flightlog[\w.]*)\s+import|import\s+(flightlog[\w.]*))", re.MULTILINE)


def _module_path(name: str, roots: dict[str, Path]) -> Path | None:
    """The source file of package module ``name`` (``flightlog.replay.vehicle``), if it is one."""
    for package in sorted(roots, key=len, reverse=True):
        if name == package or name.startswith(package + "."):
            rest = name[len(package):].lstrip(".").split(".") if name != package else []
            base = roots[package].joinpath(*rest) if rest else roots[package]
            for candidate in (base.with_suffix(".py") if rest else None, base / "__init__.py"):
                if candidate is not None and candidate.is_file():
                    return candidate
    return None


def kernel_source_files() -> list[Path]:
    """The package source files that compile kernels with this module and every package module
    they import from, transitively (sorted): a kernel freezes the module-level constants it reads
    (``MAX_MOTORS``, state indices) at compile time, so a change to a module that only defines
    them must recompile the kernels too."""
    roots = {}
    for name in KERNEL_PACKAGES:
        dirs = _package_dirs_of(name)
        if dirs:
            roots[name] = dirs[0]
    texts: dict[Path, bytes] = {}
    for root in dict.fromkeys(roots.values()):
        for path in sorted(root.rglob("*.py")):
            try:
                texts[path] = path.read_bytes()
            except OSError:  # pragma: no cover - unreadable file: not ours to judge
                continue
    todo = [path for path, text in texts.items() if _MARKER in text]
    used: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in used:
            continue
        used.add(path)
        for match in _IMPORT.finditer(texts[path]):
            dep = _module_path((match.group(1) or match.group(2)).decode(), roots)
            if dep is not None and dep in texts and dep not in used:
                todo.append(dep)
    return sorted(used)


@functools.lru_cache(maxsize=1)
def kernel_sources_hash() -> str:
    """sha256 (hex, 16 digits) of :func:`kernel_source_files`."""
    digest = hashlib.sha256()
    for path in kernel_source_files():
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _usable(directory: Path, private: bool) -> bool:
    """Create ``directory`` if needed and check it can hold the cache.

    ``private``: the directory must be a real directory (not a symlink) owned by this user
    and not writable by others, as a shared temp dir demands."""
    try:
        directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        if private:
            info = os.lstat(directory)
            if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or info.st_mode & 0o022:
                return False
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError:
        return False
    return True


def _candidates() -> list[tuple[Path, bool]]:
    xdg = os.environ.get("XDG_CACHE_HOME")
    home = Path(xdg) if xdg else Path.home() / ".cache"
    out = [(home / "flightlog" / "numba", False)]
    if hasattr(os, "getuid"):
        out.append((Path(tempfile.gettempdir()) / f"flightlog-{os.getuid()}" / "numba", True))
    return out


@functools.lru_cache(maxsize=1)
def cache_root() -> Path | None:
    """The folder our kernels' machine code is cached in; None: the user's ``NUMBA_CACHE_DIR``
    (numba's own setting) is in force, or no folder is writable."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    key = kernel_sources_hash()
    for base, private in _candidates():
        top = base.parent if private else base
        if private and not _usable(top, True):
            continue
        if _usable(base / key, False):
            _prune(base, keep=key)
            return base / key
    logger.debug("no writable folder for numba's cache: kernels are compiled in memory")
    return None


#: cache folders of other kernel sources unused this long are removed (another checkout or
#: installed version of flightlog may still use a folder it touched recently)
STALE_AFTER_S = 30 * 24 * 3600


def _prune(base: Path, keep: str) -> None:
    """Mark the folder in use and remove those of other sources unused for :data:`STALE_AFTER_S`."""
    now = time.time()
    try:
        os.utime(base / keep)
        for entry in base.iterdir():
            if entry.name != keep and entry.is_dir() and not entry.is_symlink() \
                    and now - entry.stat().st_mtime > STALE_AFTER_S:
                shutil.rmtree(entry, ignore_errors=True)
    except OSError:  # pragma: no cover - a concurrent prune or a vanished folder
        pass


@contextlib.contextmanager
def _numba_cache_dir(path: Path | None):
    """numba reads ``config.CACHE_DIR`` when a function is decorated (the locator keeps the path):
    set it for our decoration only, then put back what the user had."""
    from numba.core import config

    if path is None:
        yield
        return
    with _lock:
        previous = config.CACHE_DIR
        config.CACHE_DIR = str(path)
        try:
            yield
        finally:
            config.CACHE_DIR = previous


def njit(*signatures, cache: bool = False, **options):
    """``numba.njit`` with the cache placed as the module docstring says.

    Used as ``@njit``, ``@njit(cache=True, nogil=True)`` or ``@njit("signature", cache=True)``.
    """
    if len(signatures) == 1 and callable(signatures[0]) and not isinstance(signatures[0], str):
        return njit(cache=cache, **options)(signatures[0])  # bare @njit

    def decorate(func):
        import numba

        if not cache:
            return numba.njit(*signatures, **options)(func)
        with _numba_cache_dir(cache_root()):
            try:
                return numba.njit(*signatures, cache=True, **options)(func)
            except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
                if "no locator available" not in str(exc):
                    raise
                logger.debug("%s: compiled without a cache (%s)", func.__qualname__, exc)
                return numba.njit(*signatures, **options)(func)

    return decorate
