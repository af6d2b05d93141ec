"""The rclpy-only launcher runs the sim profile as processes (what `make run` does) and composed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

LAUNCHER = [sys.executable, "-m", "hopper_bringup.launcher"]


def run(args: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*LAUNCHER, *args], capture_output=True, text=True, timeout=timeout, check=False
    )


@pytest.mark.parametrize("mode", [[], ["--compose"]], ids=["processes", "composed"])
def test_sim_profile_runs_and_exits_cleanly(mode: list[str]) -> None:
    out = run(
        [
            "--profile",
            "sim",
            *mode,
            "-p",
            "sim_node.duration_s:=8.0",
            "-p",
            "sim_node.time_scale:=2.0",
        ]
    )
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "simulated 8.00 s, stopping" in text
    summary = next(
        line for line in text.splitlines() if line.startswith("[monitor]") and "msgs" in line
    )
    # The monitor runs on sim time, so the rates it reports are simulated-time rates.
    assert "servo/states" in summary and "board/state" in summary
    counts = [int(part.split(" msgs")[0].split()[-1]) for part in summary.split(";")]
    # Start-up (imports, the JIT cache, discovery) may take a few simulated seconds under load.
    assert counts[0] >= 100, summary  # 50 Hz x 8 s, minus start-up
    assert counts[1] >= 40, summary  # 20 Hz x 8 s, minus start-up
    if not mode:
        assert "sim_node exited with 0" in text and "monitor exited with 0" in text


def test_namespace_applies_to_every_node() -> None:
    out = run(["--profile", "sim", "--namespace", "hopper7", "-p", "sim_node.duration_s:=1.0"])
    assert out.returncode == 0, out.stderr
    assert "__ns:=/hopper7" in out.stdout


def test_unknown_profile_is_a_clear_error() -> None:
    out = run(["--profile", "no_such_profile"])
    assert out.returncode == 2
    assert "no profile 'no_such_profile'" in out.stderr


def test_malformed_override_is_a_clear_error() -> None:
    out = run(["--profile", "sim", "-p", "duration_s=3"])
    assert out.returncode == 2
    assert "is not [NODE.]NAME:=VALUE" in out.stderr


def test_profile_with_missing_keys_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("nodes:\n  - name: x\n    package: hopper_sim\n", encoding="utf-8")
    out = run(["--profile", str(bad)])
    assert out.returncode == 2
    assert "lacks executable, class" in out.stderr


def test_process_that_never_gets_ready_is_a_clear_error(tmp_path: Path) -> None:
    profile = tmp_path / "proc.yaml"
    profile.write_text(
        "nodes:\n"
        "  - {name: monitor, package: hopper_control, executable: monitor,"
        " class: 'hopper_control.monitor:MonitorNode'}\n"
        "processes:\n"
        f"  - name: quitter\n    command: [{sys.executable}, -c, 'print(\"nope\")']\n"
        "    ready: '{run_dir}/never'\n",
        encoding="utf-8",
    )
    out = run(["--profile", str(profile)])
    assert out.returncode == 2, out.stdout + out.stderr
    assert "process quitter exited with 0 before" in out.stderr
    assert "[quitter] nope" in out.stdout  # the child's output is relayed, prefixed


def test_process_entry_without_command_is_refused(tmp_path: Path) -> None:
    profile = tmp_path / "bad_proc.yaml"
    profile.write_text(
        "nodes:\n"
        "  - {name: monitor, package: hopper_control, executable: monitor,"
        " class: 'hopper_control.monitor:MonitorNode'}\n"
        "processes:\n  - name: x\n",
        encoding="utf-8",
    )
    out = run(["--profile", str(profile)])
    assert out.returncode == 2
    assert "processes[0] needs a name and a non-empty command list" in out.stderr
