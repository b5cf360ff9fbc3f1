"""The numba cache refresh (``guidance.models.jit_cache``): a cache whose sources changed is
deleted, one whose sources did not is kept; on a copy of the package layout in a temporary
directory, and on the real package (whose stamp matches its sources after an import)."""

from __future__ import annotations

import pytest

from guidance.models import jit_cache

pytestmark = pytest.mark.unit


def _package(root):
    for pkg, src in (("models", "def f(): return 1\n"), ("planner", "def g(): return 2\n")):
        (root / pkg / "__pycache__").mkdir(parents=True)
        (root / pkg / "a.py").write_text(src)
        for name in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc", "a.cpython-311.pyc"):
            (root / pkg / "__pycache__" / name).write_bytes(b"x")


def _names(root, pkg):
    return sorted(p.name for p in (root / pkg / "__pycache__").iterdir())


def test_a_changed_source_deletes_the_compiled_caches_and_nothing_else(tmp_path):
    _package(tmp_path)
    assert jit_cache.refresh(tmp_path)                  # no stamp yet: caches of unknown age go
    assert _names(tmp_path, "planner") == ["a.cpython-311.pyc"]
    stamp = tmp_path / "models" / "__pycache__" / jit_cache.STAMP
    assert stamp.read_text() == jit_cache.sources_hash(tmp_path)

    (tmp_path / "planner" / "__pycache__" / "a.f-1.py311.nbi").write_bytes(b"y")  # recompiled
    assert not jit_cache.refresh(tmp_path)              # same sources: kept
    assert "a.f-1.py311.nbi" in _names(tmp_path, "planner")

    (tmp_path / "models" / "a.py").write_text("def f(): return 3\n")   # a callee changes
    assert jit_cache.refresh(tmp_path)
    assert _names(tmp_path, "planner") == ["a.cpython-311.pyc"]       # its callers' go too
    assert stamp.read_text() == jit_cache.sources_hash(tmp_path)


def test_the_hash_sees_names_and_contents(tmp_path):
    _package(tmp_path)
    h0 = jit_cache.sources_hash(tmp_path)
    (tmp_path / "planner" / "b.py").write_text("")
    h1 = jit_cache.sources_hash(tmp_path)
    (tmp_path / "planner" / "b.py").rename(tmp_path / "planner" / "c.py")
    assert len({h0, h1, jit_cache.sources_hash(tmp_path)}) == 3


def test_the_installed_package_is_stamped_with_its_own_sources():
    root = jit_cache.Path(jit_cache.__file__).resolve().parent.parent
    stamp = root / "models" / "__pycache__" / jit_cache.STAMP
    assert stamp.read_text() == jit_cache.sources_hash(root)
