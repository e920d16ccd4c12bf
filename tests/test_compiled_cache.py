"""The cache of the compiled kernels: keyed by every compiled module, so that a change of one file is never
hidden by another file's cached code that has the old version compiled into it."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import manipctl
from manipctl import compiled
from manipctl.planning import kernels, rrtc
from manipctl.robot import ik_kernels

PACKAGE = Path(manipctl.__file__).resolve().parent


def test_every_module_with_compiled_code_is_listed() -> None:
    found = set()
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text()
        if re.search(r"\bnjit\b|@kernel\b|@leaf\b", text):
            found.add(path.relative_to(PACKAGE).as_posix())
    assert found == set(compiled.COMPILED_SOURCES)


def test_the_cache_directory_changes_with_any_compiled_file(tmp_path: Path) -> None:
    for name in compiled.COMPILED_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(PACKAGE / name, tmp_path / name)
    first = compiled.compiled_cache(tmp_path)
    assert first == compiled.compiled_cache(PACKAGE)
    seen = {first}
    for name in compiled.COMPILED_SOURCES:
        original = (tmp_path / name).read_text()
        (tmp_path / name).write_text(original + "\n# edited\n")
        changed = compiled.compiled_cache(tmp_path)
        assert changed not in seen
        seen.add(changed)
        (tmp_path / name).write_text(original)
        assert compiled.compiled_cache(tmp_path) == first


def test_the_kernels_are_cached_there() -> None:
    root = Path(compiled.CACHE)
    for dispatcher in (compiled.chain_frames, kernels.edge_pass, kernels.state_verdicts, rrtc.search, rrtc.shortcut,
                       ik_kernels.search):
        assert Path(dispatcher._cache.cache_path).parent == root
