"""numba's machine-code cache never decides whether flightlog works (flightlog.jit).

Each case runs a fresh Python on a *copy* of the package laid out as installed, in which no
``__pycache__`` can be created (each is a regular file), with HOME / XDG_CACHE_HOME / TMPDIR
pointing where folders can or cannot be made. Paths below a regular file cannot be created
even by root, so the cases hold whoever runs the tests. Without flightlog.jit this setup made
every module with a cached kernel fail to import ("cannot cache function ...: no locator
available").
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

PROBE_KERNEL = '''
from flightlog.jit import njit


@njit(cache=True)
def add(a, b):
    return a + b
'''

PROBE = """
import json, sys
from pathlib import Path
import flightlog.jit as jit
{setup}
import flightlog.replay.simulate  # every replay kernel is decorated at import
from flightlog._probe_kernel import add
root = jit.cache_root()
print(json.dumps({"sum": int(add(2, 3)), "root": None if root is None else str(root)}))
"""


@pytest.fixture(scope="module")
def installed_copy(tmp_path_factory) -> Path:
    """The package as a wheel lays it out, with every ``__pycache__`` made impossible."""
    site = tmp_path_factory.mktemp("site")
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(REPO / "flightlog", site / "flightlog", ignore=ignore)
    for folder in ("evaluation", "replay", "templates"):
        shutil.copytree(REPO / folder, site / "flightlog" / folder, ignore=ignore)
    (site / "flightlog" / "_probe_kernel.py").write_text(PROBE_KERNEL)
    for directory in [site, *[p for p in site.rglob("*") if p.is_dir()]]:
        (directory / "__pycache__").write_text("")
    return site


def _run(site: Path, env_extra: dict[str, str], cwd: Path, setup: str = "") -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(env_extra)
    env["PYTHONPATH"] = str(site)
    out = subprocess.run([sys.executable, "-c", PROBE.replace("{setup}", setup)], cwd=str(cwd), env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _blocked(tmp_path: Path) -> Path:
    """A regular file: nothing can be created below it."""
    block = tmp_path / "blocked"
    block.write_text("")
    return block


def test_no_writable_folder_anywhere_still_works(installed_copy, tmp_path):
    # the temp folder cannot be taken away from root (tempfile falls back to /tmp), so the
    # candidates are replaced by blocked ones; numba's own (package __pycache__, ~/.cache) fail too
    block = _blocked(tmp_path)
    setup = f"jit._candidates = lambda: [(Path({str(block)!r}) / 'a', False), (Path({str(block)!r}) / 'b', True)]"
    result = _run(installed_copy, {"HOME": str(block / "home"), "XDG_CACHE_HOME": str(block / "xdg")}, tmp_path,
                  setup)
    assert result == {"sum": 5, "root": None}  # compiled in memory


def test_read_only_home_caches_in_a_private_temp_folder(installed_copy, tmp_path):
    block = _blocked(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"HOME": str(block / "home"), "XDG_CACHE_HOME": str(block / "xdg"), "TMPDIR": str(tmp)}
    first = _run(installed_copy, env, tmp_path)
    root = Path(first["root"])
    assert first["sum"] == 5 and root.parent == tmp / f"flightlog-{os.getuid()}" / "numba"
    assert (os.stat(root.parent.parent).st_mode & 0o777) == 0o700
    assert list(root.rglob("*.nbi")) and list(root.rglob("*.nbc"))  # machine code written
    assert _run(installed_copy, env, tmp_path) == first  # and found again by the next process


def test_user_cache_folder_is_used_and_stale_sources_pruned(installed_copy, tmp_path):
    xdg = tmp_path / "xdg"
    stale = xdg / "flightlog" / "numba" / "0123456789abcdef"
    stale.mkdir(parents=True)
    recent = stale.with_name("fedcba9876543210")  # another installed version, in use
    recent.mkdir()
    old = time.time() - 40 * 24 * 3600
    os.utime(stale, (old, old))
    result = _run(installed_copy, {"XDG_CACHE_HOME": str(xdg), "TMPDIR": str(_blocked(tmp_path))}, tmp_path)
    root = Path(result["root"])
    assert root.parent == xdg / "flightlog" / "numba" and root.name != stale.name
    assert not stale.exists() and recent.exists()
    assert list(root.rglob("*.nbi"))


def test_numba_cache_dir_of_the_user_is_honoured(installed_copy, tmp_path):
    mine = tmp_path / "numba-cache"
    result = _run(installed_copy, {"NUMBA_CACHE_DIR": str(mine), "XDG_CACHE_HOME": str(tmp_path / "xdg")}, tmp_path)
    assert result == {"sum": 5, "root": None}
    assert list(mine.rglob("*.nbi")) and not (tmp_path / "xdg").exists()


def test_shared_temp_folder_must_be_private(tmp_path):
    from flightlog import jit

    open_dir = tmp_path / "flightlog-shared"
    open_dir.mkdir(mode=0o777)
    open_dir.chmod(0o777)
    assert not jit._usable(open_dir, private=True)
    link = tmp_path / "flightlog-link"
    link.symlink_to(open_dir)
    assert not jit._usable(link, private=True)
    own = tmp_path / "flightlog-own"
    assert jit._usable(own, private=True) and (own.stat().st_mode & 0o777) == 0o700


def test_cache_key_covers_every_kernel_source_and_the_modules_they_import():
    """The key hashes each kernel source (plant, simulate, mixer) and the package modules those
    import from: the mixer and plant freeze ``vehicle.MAX_MOTORS`` into their machine code, so a
    change to vehicle.py alone (more motors) must not reuse kernels compiled for the old value."""
    from flightlog import jit

    files = jit.kernel_source_files()
    names = {(p.parent.name, p.name) for p in files}
    assert {("replay", "plant.py"), ("replay", "simulate.py"), ("replay", "mixer.py")} <= names
    (vehicle,) = [p for p in files if (p.parent.name, p.name) == ("replay", "vehicle.py")]
    assert jit._MARKER not in vehicle.read_bytes()  # in the key only as a module the kernels import
    assert files == sorted(files) and len(jit.kernel_sources_hash()) == 16
