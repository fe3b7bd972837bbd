"""services/environment.py: each start appends the machine and library versions of a run."""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path

import pytest
import torch

from icac.services import environment


def test_each_start_appends_a_line_naming_the_cpu_and_library_versions(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MUJOCO_GL", "egl")
    environment.append(tmp_path, "learner")
    environment.append(tmp_path, "learner")
    lines = [json.loads(line) for line in (tmp_path / environment.FILE).read_text().splitlines()]
    assert len(lines) == 2
    first = lines[0]
    assert first["role"] == "learner" and first["cpu"]
    assert first["packages"]["torch"] == metadata.version("torch")
    assert first["packages"]["mujoco"] == metadata.version("mujoco")
    assert first["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert first["torch_threads"] == torch.get_num_threads()
    assert first["env"]["MUJOCO_GL"] == "egl"


def test_a_package_that_is_not_installed_is_recorded_as_none() -> None:
    assert environment.package_version("no-such-distribution-icac") is None


def test_an_unwritable_run_directory_raises_os_error(tmp_path: Path) -> None:
    with pytest.raises(OSError):
        environment.append(tmp_path / "missing", "learner")
