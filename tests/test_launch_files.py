"""ROS 2 launch files (ros2 launch is not on PyPI): they parse, and they start the same nodes as
the matching rclpy-only profile, with the same parameter file, and the same non-ROS processes
(``ExecuteProcess`` for a profile's ``processes``: name and program with its fixed arguments)."""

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


def launched_processes(path: Path) -> dict[str, list[str]]:
    """ExecuteProcess name -> the literal words of its cmd (substitutions left out)."""
    found = {}
    for call in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "ExecuteProcess":
            kw = {k.arg: k.value for k in call.keywords}
            assert isinstance(kw["cmd"], ast.List), f"{path.name}: cmd must be a list"
            words = [e.value for e in kw["cmd"].elts if isinstance(e, ast.Constant)]
            found[ast.literal_eval(kw["name"])] = words
    return found


@pytest.mark.parametrize("path", sorted(LAUNCH.glob("*.launch.py")), ids=lambda p: p.name)
def test_launch_file_matches_its_profile(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    assert "def generate_launch_description()" in source
    profile = load_profile(path.name.removesuffix(".launch.py"))
    expected = {(n.package, n.executable, n.name) for n in profile.nodes}
    assert launched_nodes(path) == expected
    for param_file in profile.parameter_files:
        assert f'"{param_file.name}"' in source, f"{path.name} does not load {param_file.name}"
    processes = launched_processes(path)
    assert set(processes) == {p.name for p in profile.processes}
    for spec in profile.processes:
        fixed = [word for word in spec.command if "{run_dir}" not in word]
        assert processes[spec.name] == fixed, f"{path.name}: {spec.name} runs something else"
    for key in dict(profile.parameters):  # per-run overrides need a launch-side equivalent
        node, _, param = key.rpartition(".")
        assert f'"{param}":' in source, f"{path.name}: no {param} for {node}"


PROFILES = Path(__file__).resolve().parents[1] / "hopper_bringup" / "profiles"


@pytest.mark.parametrize("path", sorted(PROFILES.glob("*.yaml")), ids=lambda p: p.name)
def test_profile_nodes_are_in_the_registry(path: Path) -> None:
    from hopper_bringup.nodes import NODE_CLASSES

    for node in load_profile(str(path)).nodes:
        assert NODE_CLASSES.get(node.name) == node.class_path, f"{path.name}: {node.name}"
