"""Test-session setup: a fresh manipctl cache, so no test depends on what earlier runs left on disk."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    previous = os.environ.get("MANIPCTL_CACHE_DIR")
    # subprocesses started by tests (the CLI) inherit it
    os.environ["MANIPCTL_CACHE_DIR"] = str(tmp_path_factory.mktemp("manipctl-cache"))
    yield
    if previous is None:
        os.environ.pop("MANIPCTL_CACHE_DIR", None)
    else:
        os.environ["MANIPCTL_CACHE_DIR"] = previous
