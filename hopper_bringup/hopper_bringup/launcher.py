"""The rclpy-only launcher: start a profile's nodes as processes, or composed in one process.

ROS 2 ``launch`` is not on PyPI, so CI and robots without a full ROS 2 install start the stack
with this. Process mode runs each node's installed executable with ``--ros-args`` (namespace,
parameter files, ``use_sim_time``) and stops them all with SIGINT when a required node exits,
the duration ends, or the launcher itself is interrupted. Compose mode builds the same node
classes in this process on one executor, for a small companion computer.

A profile's ``processes`` (device emulators) are started first in both modes, as child
processes, each awaited until it prints its ``ready`` text; they are stopped (SIGINT) after
the nodes, so the drivers still reach the devices when they turn torque off. ``{run_dir}`` in
commands and parameters is a fresh directory under /tmp, removed at exit.

    launcher --profile sim --duration 10
    launcher --profile sim --compose --namespace hopper1
    launcher --profile emulated --duration 5
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import dataclasses
import importlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter

from hopper_bringup.overrides import check_overrides
from hopper_bringup.profile import (
    RESPAWN_DELAY_CAP_S,
    NodeSpec,
    ProcessSpec,
    Profile,
    ProfileError,
    expand,
    load_profile,
)
from hopper_core.security.policy import enclave_path
from hopper_ros.runner import (
    COMPOSED_DEFAULT_EXECUTOR,
    DEFAULT_EXECUTOR,
    EXECUTOR_ENV,
    EXECUTORS,
    executor_name,
    make_executor,
    spin_for,
)
from hopper_ros.stacks import STACKS_SIGNAL, native_stacks, native_stacks_wanted

STOP_GRACE_S = 5.0
#: How long a node that ignored SIGINT gets to print its stacks before its SIGTERM, s.
STACKS_GRACE_S = 0.5

_PR_SET_PDEATHSIG = 1
# Resolved once, here: after fork, in the child, nothing but the call itself should run.
_prctl = (
    getattr(ctypes.CDLL(None, use_errno=True), "prctl", None) if sys.platform == "linux" else None
)


def _die_with_launcher(launcher_pid: int) -> Callable[[], None]:
    """A ``preexec_fn``: the child gets SIGKILL when the launcher dies (even by SIGKILL).

    ``PR_SET_PDEATHSIG`` survives ``exec`` (also the ROS wheels' re-exec at start-up); the
    parent check closes the race of a launcher that died before the call.
    """

    def preexec() -> None:
        if _prctl is not None:
            _prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != launcher_pid:
            os.kill(os.getpid(), signal.SIGKILL)

    return preexec


def spawn_child(argv: list[str], **kwargs: Any) -> subprocess.Popen[Any]:
    """Start a child of the launcher: its own session (a terminal's Ctrl-C reaches only the
    launcher, which stops children in order), and killed by the kernel if the launcher dies."""
    # preexec_fn and threads (the output pumps): safe here, the hook takes no lock, imports
    # nothing and allocates nothing beyond the call into the already-resolved prctl.
    return subprocess.Popen(
        argv,
        start_new_session=True,
        preexec_fn=_die_with_launcher(os.getpid()),  # noqa: PLW1509
        **kwargs,
    )


def executable_path(spec: NodeSpec) -> Path:
    """Installed path of a node's console script (``<prefix>/lib/<package>/<executable>``)."""
    try:
        prefix = Path(get_package_prefix(spec.package))
    except PackageNotFoundError as e:
        raise ProfileError(f"package {spec.package!r} is not installed (source env.sh?)") from e
    path = prefix / "lib" / spec.package / spec.executable
    if not path.exists():
        raise ProfileError(f"{spec.package} has no executable {spec.executable!r} at {path}")
    return path


def ros_args(
    profile: Profile, spec: NodeSpec, namespace: str, overrides: dict[str, str]
) -> list[str]:
    """The ``--ros-args`` of one node: its name, namespace, parameter files and overrides."""
    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    if namespace:
        args += ["-r", f"__ns:=/{namespace.strip('/')}"]
    for f in profile.parameter_files:
        args += ["--params-file", str(f)]
    if profile.use_sim_time and not spec.clock_source:
        args += ["-p", "use_sim_time:=true"]
    for key, value in overrides.items():
        node, _, param = key.rpartition(".")
        if node in ("", spec.name):
            args += ["-p", f"{param}:={value}"]
    if profile.security:  # its own SROS2 identity (ignored while ROS_SECURITY_ENABLE is off)
        args += ["--enclave", enclave_path(spec.name)]
    return args


def _stop_children(children: dict[str, subprocess.Popen[Any]], nodes: bool = False) -> int:
    """SIGINT every child still running, escalate after a grace period; return worst rc.
    A node (``nodes``: our own mains, hopper_ros.runner) that ignored SIGINT is asked for its
    threads' stacks first, so the log says where it was stuck."""
    for p in children.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_GRACE_S
    for name, p in children.items():
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            stacks = ""
            if nodes:
                p.send_signal(STACKS_SIGNAL)
                stacks = " (its threads' stacks are in its output above)"
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(timeout=STACKS_GRACE_S)
                if p.poll() is None and native_stacks_wanted():
                    print(f"[launcher] {name}'s native stacks:\n{native_stacks(p.pid)}", flush=True)
            print(
                f"[launcher] {name} ignored SIGINT for {STOP_GRACE_S} s{stacks}: SIGTERM",
                flush=True,
            )
            p.terminate()
            try:
                p.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    worst = 0
    for name, p in children.items():
        rc = p.returncode
        print(f"[launcher] {name} exited with {rc}", flush=True)
        if rc != 0:
            worst = rc if worst == 0 else worst
    return worst


class AuxProcesses:
    """The profile's non-ROS programs (emulators): started before the nodes, stopped after."""

    def __init__(self, specs: tuple[ProcessSpec, ...], run_dir: Path, namespace: str = "") -> None:
        self.specs = specs
        self.run_dir = run_dir
        self.namespace = namespace
        self.children: dict[str, subprocess.Popen[str]] = {}
        self._pumps: list[threading.Thread] = []

    def start(self) -> None:
        for spec in self.specs:
            argv, ready = spec.expand(self.run_dir, self.namespace)
            print(f"[launcher] starting {spec.name}: {' '.join(argv)}", flush=True)
            try:
                proc = spawn_child(
                    argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
                )
            except OSError as e:
                raise ProfileError(f"process {spec.name}: cannot run {argv[0]!r}: {e}") from e
            self.children[spec.name] = proc
            seen = threading.Event()
            pump = threading.Thread(
                target=self._pump, args=(spec.name, proc, ready, seen), daemon=True
            )
            pump.start()
            self._pumps.append(pump)
            if ready is None:
                continue
            deadline = time.monotonic() + spec.ready_timeout_s
            while not seen.wait(0.05):
                if proc.poll() is not None:
                    raise ProfileError(
                        f"process {spec.name} exited with {proc.returncode} before {ready!r}"
                    )
                if time.monotonic() > deadline:
                    raise ProfileError(
                        f"process {spec.name} did not print {ready!r} "
                        f"within {spec.ready_timeout_s} s"
                    )

    @staticmethod
    def _pump(
        name: str, proc: subprocess.Popen[str], ready: str | None, seen: threading.Event
    ) -> None:
        # Drains the child's output (a full pipe would block it) and relays it, prefixed.
        assert proc.stdout is not None
        for line in proc.stdout:
            print(f"[{name}] {line.rstrip()}", flush=True)
            if ready is not None and ready in line:
                seen.set()

    def stop(self) -> int:
        rc = _stop_children(dict(reversed(list(self.children.items()))))
        for pump in self._pumps:
            pump.join(1.0)
        return rc


class ProcessLauncher:
    """Runs each node of a profile as a child process and stops them together."""

    def __init__(
        self,
        profile: Profile,
        namespace: str,
        overrides: dict[str, str],
        run_dir: Path | None = None,
    ) -> None:
        self.profile = profile
        self.namespace = namespace
        self.overrides = overrides
        self.children: dict[str, subprocess.Popen[bytes]] = {}
        self.aux = AuxProcesses(
            profile.processes, run_dir or Path(tempfile.gettempdir()), namespace
        )
        self._stop_requested = False
        self._specs = {spec.name: spec for spec in profile.nodes}
        self.restarts: dict[str, int] = {spec.name: 0 for spec in profile.nodes}
        self._respawn_at: dict[str, float] = {}  # name -> monotonic time of its next start
        self._done: set[str] = set()  # exited for good (not respawnable, or limit reached)

    def request_stop(self, signum: int, _frame: FrameType | None) -> None:
        print(f"[launcher] signal {signum}: stopping", flush=True)
        self._stop_requested = True

    def _start_node(self, spec: NodeSpec) -> None:
        cmd = [
            str(executable_path(spec)),
            *ros_args(self.profile, spec, self.namespace, self.overrides),
        ]
        print(f"[launcher] starting {spec.name}: {' '.join(cmd)}", flush=True)
        self.children[spec.name] = spawn_child(cmd)

    def start(self) -> None:
        self.aux.start()
        for spec in self.profile.nodes:
            self._start_node(spec)

    def respawn_delay(self, spec: NodeSpec) -> float:
        """Wait before the next restart of ``spec``: doubled on each restart, capped."""
        return min(spec.respawn_delay_s * 2.0 ** self.restarts[spec.name], RESPAWN_DELAY_CAP_S)

    def supervise(self, now: float) -> set[str]:
        """Handle exited children (schedule or perform respawns); return the names gone for good."""
        for name, proc in self.children.items():
            if name in self._done or name in self._respawn_at or proc.poll() is None:
                continue
            spec = self._specs[name]
            limit = spec.respawn_max
            if spec.respawn and (limit < 0 or self.restarts[name] < limit):
                delay = self.respawn_delay(spec)
                self._respawn_at[name] = now + delay
                print(
                    f"[launcher] {name} exited with {proc.returncode}: respawn "
                    f"{self.restarts[name] + 1}/{'unlimited' if limit < 0 else limit} "
                    f"in {delay:.1f} s",
                    flush=True,
                )
            else:
                if spec.respawn:
                    print(
                        f"[launcher] {name} exited with {proc.returncode}: respawn limit "
                        f"{limit} reached, not restarting",
                        flush=True,
                    )
                self._done.add(name)
        for name, when in list(self._respawn_at.items()):
            if now >= when:
                del self._respawn_at[name]
                self.restarts[name] += 1
                spec = self._specs[name]
                limit = "unlimited" if spec.respawn_max < 0 else spec.respawn_max
                print(f"[launcher] respawning {name} ({self.restarts[name]}/{limit})", flush=True)
                self._start_node(spec)
        return set(self._done)

    def wait(self, duration_s: float) -> None:
        deadline = time.monotonic() + duration_s if duration_s > 0 else float("inf")
        required = {s.name for s in self.profile.nodes if s.required}
        while not self._stop_requested and time.monotonic() < deadline:
            exited = self.supervise(time.monotonic())
            if exited & required or exited == set(self.children):
                print(
                    f"[launcher] {', '.join(sorted(exited))} exited: stopping the rest", flush=True
                )
                return
            time.sleep(0.1)

    def stop(self) -> int:
        """Stop the nodes (SIGINT, escalating), then the processes; return the worst rc."""
        rc = _stop_children(dict(self.children), nodes=True)
        aux_rc = self.aux.stop()
        return rc or aux_rc


def _coerce(value: str) -> Any:
    return yaml.safe_load(value)


def run_composed(
    profile: Profile,
    namespace: str,
    overrides: dict[str, str],
    duration_s: float,
    run_dir: Path | None = None,
    *,
    executor_name: str = DEFAULT_EXECUTOR,
) -> int:
    """Build every node class in this process and spin them on one executor.

    The profile's processes (emulators) still run as child processes, started first and
    stopped after the nodes; the result is the worst exit code among them (0 when all are).
    """
    aux = AuxProcesses(profile.processes, run_dir or Path(tempfile.gettempdir()), namespace)
    rc = 0
    try:
        aux.start()
        rc = _spin_composed(profile, namespace, overrides, duration_s, executor_name)
    finally:
        aux_rc = aux.stop()
    return rc or aux_rc


def _spin_composed(
    profile: Profile,
    namespace: str,
    overrides: dict[str, str],
    duration_s: float,
    executor_name: str = DEFAULT_EXECUTOR,
) -> int:
    rclpy.init()
    nodes = []
    try:
        for spec in profile.nodes:
            module_name, _, class_name = spec.class_path.partition(":")
            cls = getattr(importlib.import_module(module_name), class_name)
            params = profile.parameters_for(spec.name)
            if profile.use_sim_time and not spec.clock_source:
                params["use_sim_time"] = True
            for key, value in overrides.items():
                node, _, param = key.rpartition(".")
                if node in ("", spec.name):
                    params[param] = _coerce(value)
            nodes.append(
                cls(
                    namespace=namespace,
                    parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
                )
            )
        # Nodes never block in callbacks (STYLE 11; the hardware drivers do their I/O on
        # their own worker threads and await it asynchronously), so one thread serves them all.
        try:
            executor = make_executor(executor_name)
        except ValueError as e:
            raise ProfileError(str(e)) from e
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + duration_s if duration_s > 0 else float("inf")
        try:
            while rclpy.ok() and time.monotonic() < deadline:
                if any(getattr(n, "finished", False) for n in nodes):
                    break
                spin_for(executor, 0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        for node in nodes:
            summary = getattr(node, "summary", None)
            if callable(summary):
                print(f"[{node.get_name()}] {summary()}", flush=True)
        executor.shutdown()
        failed = [n.get_name() for n in nodes if getattr(n, "failed", False)]
        if failed:
            print(f"[launcher] failed: {', '.join(failed)}", flush=True)
        return 1 if failed else 0
    finally:
        for node in nodes:
            release = getattr(node, "release", None)
            if callable(release):
                release()  # hardware nodes: torque off, port closed, worker joined
            node.destroy_node()
        rclpy.try_shutdown()


def without_mission(profile: Profile) -> Profile:
    """The profile without its mission node: the stack stays up for an operator."""
    return dataclasses.replace(
        profile, nodes=tuple(n for n in profile.nodes if n.name != "mission")
    )


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="launcher", description=__doc__.split("\n\n")[0])
    parser.add_argument("--profile", default="sim", help="profile name or path (default: sim)")
    parser.add_argument("--namespace", default=os.environ.get("HOPPER_NAMESPACE", ""))
    parser.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="wall seconds before stopping (0 = until Ctrl-C)",
    )
    parser.add_argument("--compose", action="store_true", help="all nodes in this process")
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default=None,
        help=f"executor of every node, composed or in processes (they inherit it as "
        f"{EXECUTOR_ENV}; default: {EXECUTOR_ENV} if set, else {DEFAULT_EXECUTOR} in "
        f"processes and {COMPOSED_DEFAULT_EXECUTOR} composed)",
    )
    parser.add_argument(
        "--no-mission",
        action="store_true",
        help="operator mode: leave out the profile's mission, keep the stack up until Ctrl-C",
    )
    parser.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="[NODE.]NAME:=VALUE",
        help="parameter override, e.g. -p sim_node.time_scale:=5.0",
    )
    args = parser.parse_args(argv)
    if args.executor is None:
        args.executor = executor_name(composed=args.compose)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    run_dir: Path | None = None
    try:
        cli_overrides = {}
        for item in args.param:
            key, sep, value = item.partition(":=")
            if not sep or not key:
                raise ProfileError(f"parameter override {item!r} is not [NODE.]NAME:=VALUE")
            cli_overrides[key] = value
        profile = load_profile(args.profile)
        if args.no_mission:
            profile = without_mission(profile)
        cli_overrides = check_overrides(profile, cli_overrides)
        print(f"[launcher] profile {profile.path} ({profile.description})", flush=True)
        # one directory per run: concurrent runs never share a pty link
        run_dir = Path(tempfile.mkdtemp(prefix="hopper-run-", dir="/tmp"))
        overrides = {
            **profile.overrides(run_dir),
            **{k: expand(v, run_dir) for k, v in cli_overrides.items()},
        }
        if args.compose and profile.security:
            raise ProfileError(
                f"profile {profile.path} runs each node in its SROS2 enclave: one process has "
                "one enclave, so it cannot be composed; run it without --compose"
            )
        if args.compose:
            return run_composed(
                profile,
                args.namespace,
                overrides,
                args.duration,
                run_dir,
                executor_name=args.executor,
            )
        os.environ[EXECUTOR_ENV] = args.executor  # every node process spins on it
        launcher = ProcessLauncher(profile, args.namespace, overrides, run_dir)
        signal.signal(signal.SIGINT, launcher.request_stop)
        signal.signal(signal.SIGTERM, launcher.request_stop)
        try:
            launcher.start()
            launcher.wait(args.duration)
        finally:
            rc = launcher.stop()
        return rc
    except ProfileError as e:
        print(f"[launcher] error: {e}", file=sys.stderr)
        return 2
    finally:
        if run_dir is not None:
            shutil.rmtree(run_dir, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
