"""ROS 2 launch files (ros2 launch is not on PyPI): they parse, and they start the same nodes as
the matching rclpy-only profile, with the same parameter file."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from hopper_bringup.profile import load_profile

LAUNCH = Path(__file__).resolve().parents[1] / "hopper_bringup" / "launch"


def launched_nodes(path: Path) -> set[tuple[str, str, str]]:
    nodes = set()
    for call in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            nodes.add(tuple(ast.literal_eval(kw[key]) for key in ("package", "executable", "name")))
    return nodes


@pytest.mark.parametrize("path", sorted(LAUNCH.glob("*.launch.py")), ids=lambda p: p.name)
def test_launch_file_matches_its_profile(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    assert "def generate_launch_description()" in source
    profile = load_profile(path.name.removesuffix(".launch.py"))
    expected = {(n.package, n.executable, n.name) for n in profile.nodes}
    assert launched_nodes(path) == expected
    for param_file in profile.parameter_files:
        assert f'"{param_file.name}"' in source, f"{path.name} does not load {param_file.name}"
