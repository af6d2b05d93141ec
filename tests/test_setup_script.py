"""scripts/setup.sh fails loudly, naming what is missing, before it changes anything."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SETUP = ROOT / "scripts" / "setup.sh"
BASH = shutil.which("bash") or "/bin/bash"


def run_setup(env_overrides: dict[str, str]) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **env_overrides}
    return subprocess.run(
        [BASH, str(SETUP)], capture_output=True, text=True, env=env, timeout=120, check=False
    )


def fake_bin(tmp_path: Path, tools: dict[str, str]) -> Path:
    """A PATH holding only the given tools (name -> script body) plus the shell basics."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name in (
        "cat",
        "sha256sum",
        "cut",
        "mkdir",
        "flock",
        "dirname",
        "grep",
        "sort",
        "find",
        "xargs",
        "cksum",
        "printf",
        "rm",
    ):
        real = subprocess.run(
            ["bash", "-c", f"command -v {name}"], capture_output=True, text=True, check=False
        ).stdout.strip()
        if real:
            (bin_dir / name).symlink_to(real)
    for name, body in tools.items():
        path = bin_dir / name
        path.write_text("#!/bin/bash\n" + body + "\n", encoding="utf-8")
        path.chmod(0o755)
    return bin_dir


def test_wrong_python_version_is_named(tmp_path: Path) -> None:
    bin_dir = fake_bin(tmp_path, {"python3.10": "echo 3.10"})
    out = run_setup({"HOPPER_PYTHON": str(bin_dir / "python3.10"), "PATH": str(bin_dir)})
    assert out.returncode == 1
    assert "Python 3.11 is required" in out.stderr and "found 3.10" in out.stderr


def test_missing_python_is_named(tmp_path: Path) -> None:
    out = run_setup({"HOPPER_PYTHON": str(tmp_path / "nope"), "PATH": str(fake_bin(tmp_path, {}))})
    assert out.returncode == 1
    assert "no Python found" in out.stderr


@pytest.mark.parametrize(
    ("missing", "message"), [("cmake", "cmake is missing"), ("cc", "no C compiler")]
)
def test_missing_build_tool_is_named(tmp_path: Path, missing: str, message: str) -> None:
    real_python = subprocess.run(
        ["bash", "-c", "command -v python3.11 || command -v python3"],
        capture_output=True,
        text=True,
        check=False,
    ).stdout.strip()
    tools = {
        "python3.11": f'exec {real_python} "$@"',
        "cc": "exit 0",
        "gcc": "exit 0",
        "c++": "exit 0",
        "g++": "exit 0",
        "cmake": "exit 0",
        "make": "exit 0",
    }
    for name in [missing] if missing != "cc" else ["cc", "gcc"]:
        tools.pop(name)
    bin_dir = fake_bin(tmp_path, tools)
    out = run_setup({"HOPPER_PYTHON": str(bin_dir / "python3.11"), "PATH": str(bin_dir)})
    assert out.returncode == 1, out.stdout + out.stderr
    assert message in out.stderr
