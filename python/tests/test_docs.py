"""The worked examples of docs/python.md run as written."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from conftest import REPO

DOC = REPO / "docs" / "python.md"


def examples() -> list[str]:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    # the first two blocks are the complete worked example; the later ones are fragments
    return blocks[:2]


def test_worked_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    os.symlink(REPO / "scenarios", tmp_path / "scenarios")
    namespace: dict[str, object] = {}
    for k, code in enumerate(examples()):
        exec(compile(code, f"{DOC}:example {k + 1}", "exec"), namespace)
    assert (tmp_path / "drop.h5").exists() and (tmp_path / "drop.xmf").exists()
    assert (tmp_path / "drop_energy.png").read_bytes()[:4] == b"\x89PNG"
