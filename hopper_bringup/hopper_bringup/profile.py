"""Launch profiles: which nodes make up a robot, with which parameters.

A profile is a small YAML file (``profiles/<name>.yaml``) read by the rclpy-only launcher. The
ROS 2 launch files in ``launch/`` describe the same graphs for robots with a full ROS 2 install.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import get_package_share_directory


class ProfileError(ValueError):
    """A profile file is missing, malformed or names something that does not exist."""


@dataclass(frozen=True)
class NodeSpec:
    name: str
    package: str
    executable: str
    class_path: str  # "module:Class", for composition into one process
    clock_source: bool = False
    required: bool = False


@dataclass(frozen=True)
class Profile:
    path: Path
    description: str
    use_sim_time: bool
    parameter_files: tuple[Path, ...]
    nodes: tuple[NodeSpec, ...] = field(default_factory=tuple)

    def parameters_for(self, node_name: str) -> dict[str, Any]:
        """Merged ``ros__parameters`` for ``node_name`` from every parameter file (later wins)."""
        merged: dict[str, Any] = {}
        for path in self.parameter_files:
            data = load_parameter_file(path)
            section = data.get(node_name) or data.get("/" + node_name) or {}
            merged.update(flatten_parameters(section.get("ros__parameters", {})))
        return merged


def flatten_parameters(params: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested YAML mappings as ROS 2 dotted parameter names (``battery.cells``)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(flatten_parameters(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def share_dir() -> Path:
    """hopper_bringup's share directory (installed), or the source tree when run from it."""
    try:
        return Path(get_package_share_directory("hopper_bringup"))
    except (LookupError, ValueError):
        return Path(__file__).resolve().parents[1]


def load_parameter_file(path: Path) -> dict[str, Any]:
    """A ROS 2 parameter YAML: ``{node_name: {ros__parameters: {...}}}``."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ProfileError(f"cannot read parameter file {path}: {e}") from e
    except yaml.YAMLError as e:
        raise ProfileError(f"parameter file {path} is not valid YAML: {e}") from e
    if not isinstance(data, dict):
        raise ProfileError(f"parameter file {path}: top level must be a mapping of node names")
    for node, section in data.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ProfileError(f"parameter file {path}: node {node!r} has no 'ros__parameters' key")
        if not isinstance(section["ros__parameters"], dict):
            raise ProfileError(f"parameter file {path}: {node}.ros__parameters must be a mapping")
    return data


def _resolve(name_or_path: str, subdir: str, suffix: str) -> Path:
    candidate = Path(name_or_path)
    if candidate.suffix == suffix and candidate.exists():
        return candidate.resolve()
    for base in (share_dir(), Path(__file__).resolve().parents[1]):
        path = (
            base
            / subdir
            / (name_or_path if name_or_path.endswith(suffix) else name_or_path + suffix)
        )
        if path.exists():
            return path
    raise ProfileError(f"no {subdir[:-1]} {name_or_path!r} (looked in {share_dir() / subdir})")


def load_profile(name_or_path: str) -> Profile:
    """Read a profile by name (``sim``) or path; raises :class:`ProfileError` naming the problem."""
    path = _resolve(name_or_path, "profiles", ".yaml")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        raise ProfileError(f"profile {path} is not valid YAML: {e}") from e
    if not isinstance(raw, dict) or not isinstance(raw.get("nodes"), list) or not raw["nodes"]:
        raise ProfileError(f"profile {path}: needs a non-empty 'nodes' list")
    nodes = []
    for i, entry in enumerate(raw["nodes"]):
        missing = [k for k in ("name", "package", "executable", "class") if k not in entry]
        if missing:
            raise ProfileError(f"profile {path}: nodes[{i}] lacks {', '.join(missing)}")
        nodes.append(
            NodeSpec(
                name=str(entry["name"]),
                package=str(entry["package"]),
                executable=str(entry["executable"]),
                class_path=str(entry["class"]),
                clock_source=bool(entry.get("clock_source", False)),
                required=bool(entry.get("required", False)),
            )
        )
    files = tuple(_resolve(str(f), "config", ".yaml") for f in raw.get("parameter_files", []))
    for f in files:
        load_parameter_file(f)
    return Profile(
        path=path,
        description=str(raw.get("description", "")),
        use_sim_time=bool(raw.get("use_sim_time", False)),
        parameter_files=files,
        nodes=tuple(nodes),
    )
