"""Compiled report templates are cached only in a private folder of this user."""

from __future__ import annotations

import os
import stat

import jinja2
import pytest

from flightlog.app.report import templatecache


def test_private_cache_folder_is_created_and_used(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("FLIGHTLOG_NO_TEMPLATE_CACHE", raising=False)
    folder = templatecache.cache_dir()
    assert folder == tmp_path / "flightlog" / "templates"
    assert stat.S_IMODE(folder.stat().st_mode) & 0o077 == 0
    env = jinja2.Environment(loader=jinja2.DictLoader({"t": "{{ x }}!"}), bytecode_cache=templatecache.bytecode_cache())
    assert env.get_template("t").render(x=1) == "1!"
    assert any(folder.iterdir())  # the compiled template was stored
    again = jinja2.Environment(loader=jinja2.DictLoader({"t": "{{ x }}?"}), bytecode_cache=templatecache.bytecode_cache())
    assert again.get_template("t").render(x=2) == "2?"  # a changed source is compiled again, never the stale code


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX only")
def test_a_folder_others_may_write_is_not_used(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = tmp_path / "flightlog" / "templates"
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    assert templatecache.cache_dir() is None and templatecache.bytecode_cache() is None


def test_switched_off_or_unwritable(tmp_path, monkeypatch):
    monkeypatch.setenv("FLIGHTLOG_NO_TEMPLATE_CACHE", "1")
    assert templatecache.cache_dir() is None
    monkeypatch.delenv("FLIGHTLOG_NO_TEMPLATE_CACHE")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert templatecache.cache_dir() is None
