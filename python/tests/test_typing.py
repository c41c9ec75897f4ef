"""The hand-written stub matches the compiled module, and the package type-checks (mypy --strict)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import REPO

pytest.importorskip("mypy")


def test_stub_matches_the_compiled_module(tmp_path_factory: pytest.TempPathFactory) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "fissure._core"],
        cwd=tmp_path_factory.mktemp("stubtest"),  # the installed package, not the source tree
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert p.returncode == 0, p.stdout + p.stderr


def test_package_type_checks(pytestconfig: pytest.Config) -> None:
    cache = pytestconfig.cache.mkdir("mypy") if pytestconfig.cache is not None else None
    args = [sys.executable, "-m", "mypy", "--config-file", str(REPO / "pyproject.toml")]
    if cache is not None:
        args += ["--cache-dir", str(cache)]
    p = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=600, check=False)
    assert p.returncode == 0, p.stdout + p.stderr
