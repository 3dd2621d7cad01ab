"""numba's cache folder follows the package's sources: a kernel carries the
code it calls from other modules, so any source edit must renew them all."""

import shutil

import numba

import twin


def test_the_cache_folder_is_named_for_every_source(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("x = 1\n")
    (root / "sub" / "b.py").write_text("y = 2\n")
    (root / "data.toml").write_text("z = 3\n")
    first = twin.source_fingerprint(root)
    assert len(first) == 16 and first == twin.source_fingerprint(root)
    (root / "data.toml").write_text("z = 4\n")  # not a source
    assert twin.source_fingerprint(root) == first
    (root / "sub" / "b.py").write_text("y = 3\n")  # an edit in any module
    second = twin.source_fingerprint(root)
    assert second != first
    shutil.move(root / "sub" / "b.py", root / "c.py")  # the same text under another name
    third = twin.source_fingerprint(root)
    assert third not in (first, second)
    (root / "cli").mkdir()
    (root / "cli" / "main.py").write_text("print('hello')\n")  # the commands hold no kernel
    assert twin.source_fingerprint(root) == third
    assert twin.compile_cache_dir(root, parent=str(tmp_path / "cache")) == tmp_path / "cache" / twin.source_fingerprint(root)
    assert twin.compile_cache_dir(root) == root / "__pycache__" / "numba" / twin.source_fingerprint(root)


def test_numba_caches_in_the_folder_of_these_sources():
    assert numba.config.CACHE_DIR.endswith(twin.source_fingerprint())
