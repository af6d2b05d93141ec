"""hopper_core stays ROS-free and never reads the clock or a global random generator itself."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[2] / "src" / "hopper_core" / "hopper_core"
# The wall-clock edge: command-line tools build their SystemClock here and pass it in.
CLOCK_EDGE = {CORE / "cli" / "realtime.py"}
FORBIDDEN_CALLS = {
    ("time", "time"),
    ("time", "monotonic"),
    ("time", "perf_counter"),
    ("time", "sleep"),
    ("datetime", "now"),
    ("random", "random"),
    ("random", "seed"),
    ("random", "randint"),
    ("random", "uniform"),
    ("random", "gauss"),
    ("np.random", "rand"),
    ("np.random", "randn"),
    ("np.random", "seed"),
    ("numpy.random", "rand"),
    ("numpy.random", "seed"),
}


def _dotted(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{_dotted(node.value)}.{node.attr}"
    return ""


def test_core_sources_exist() -> None:
    assert len(list(CORE.rglob("*.py"))) >= 5


def test_core_never_imports_rclpy() -> None:
    offenders = []
    for path in CORE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [
                f"{path}: {n}" for n in names if n.split(".")[0] in {"rclpy", "rosidl_runtime_py"}
            ]
    assert not offenders


def test_core_does_not_read_clock_or_global_random() -> None:
    offenders = []
    for path in CORE.rglob("*.py"):
        if path in CLOCK_EDGE:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                owner = _dotted(node.func.value)
                if (owner, node.func.attr) in FORBIDDEN_CALLS:
                    offenders.append(
                        f"{path.relative_to(CORE)}:{node.lineno}: {owner}.{node.func.attr}()"
                    )
    assert not offenders, "clock/global RNG read inside hopper_core:\n" + "\n".join(offenders)


def test_core_imports_without_rclpy_on_the_path() -> None:
    code = (
        "import sys, importlib, pkgutil\n"
        "sys.modules['rclpy'] = None\n"
        "import hopper_core\n"
        "for m in pkgutil.walk_packages(hopper_core.__path__, 'hopper_core.'):\n"
        "    importlib.import_module(m.name)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
