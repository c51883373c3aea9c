"""Where the report's compiled templates are kept between runs (a jinja2 bytecode cache).

Compiling ``report.html`` costs about as much CPU as rendering it, on every run. jinja2 can keep
the compiled code; it checks each entry against the template source's checksum, so a changed
template is compiled again. Compiled code is executed when loaded, so the folder must be this
user's alone: ``$XDG_CACHE_HOME/flightlog/templates`` or ``~/.cache/flightlog/templates``,
created private (0700), used only when it is a real directory owned by this user that nobody
else may write. Otherwise (a read-only or shared home) templates are compiled in memory: the
cache is never needed for correctness. ``FLIGHTLOG_NO_TEMPLATE_CACHE=1`` switches it off.
"""

from __future__ import annotations

import logging
import os
import stat
from pathlib import Path

import jinja2

logger = logging.getLogger(__name__)


def cache_dir() -> Path | None:
    """The private folder for compiled templates, or None when there is none to use."""
    if os.environ.get("FLIGHTLOG_NO_TEMPLATE_CACHE") or not hasattr(os, "getuid"):
        return None
    xdg = os.environ.get("XDG_CACHE_HOME")
    try:
        base = Path(xdg) if xdg else Path.home() / ".cache"
        folder = base / "flightlog" / "templates"
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = folder.lstat()
    except (OSError, RuntimeError) as exc:  # no home, read-only file system, ...
        logger.debug("no template cache: %s", exc)
        return None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        logger.debug("no template cache: %s is not a private folder of this user", folder)
        return None
    if not os.access(folder, os.W_OK | os.X_OK):
        return None
    return folder


def bytecode_cache() -> jinja2.BytecodeCache | None:
    """A jinja2 bytecode cache in :func:`cache_dir` (None: compile in memory)."""
    folder = cache_dir()
    return None if folder is None else jinja2.FileSystemBytecodeCache(str(folder), "flightlog-%s.cache")
