"""The operator's face end to end: the stack in operator mode, driven by `hopper` subprocesses.

One stack (profile sim, no mission) per module; every CLI call is a subprocess with --json, its
exit status the ErrorCode. Waits are bounded by generous timeouts, never by sleeps.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from _domains import claim, release
from _procs import child

from hopper_core import names

#: One stack for the module's tests, which follow each other (the suite runs on two workers).
pytestmark = pytest.mark.xdist_group("operator_cli")


HOPPER = [sys.executable, "-m", "hopper_tools.cli", "--json", "--timeout", "60"]


#: The stack's ROS domain (the per-test domain fixture must not move the CLI off it).
STACK_ENV: dict[str, str] = {}
#: Where the stack's output goes (shown when a check fails).
STACK_LOG: dict[str, Path] = {}


def hopper(*args: str, timeout: float = 400.0) -> tuple[int, dict[str, Any]]:
    out = subprocess.run(
        [*HOPPER, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env={**os.environ, **STACK_ENV},
    )
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    assert lines, f"rc {out.returncode}\n{out.stdout}\n{out.stderr[-3000:]}"
    return out.returncode, json.loads(lines[-1])


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[subprocess.Popen[str]]:
    """The sim profile in operator mode, on a domain of this module."""
    domain = claim(int(os.environ["HOPPER_TEST_DOMAIN_ID"]) + 57)
    STACK_ENV["ROS_DOMAIN_ID"] = str(domain)
    out_dir = tmp_path_factory.mktemp("bag")
    STACK_LOG["path"] = out_dir.parent / "stack.log"
    log = STACK_LOG["path"].open("w")
    proc = child(
        [
            sys.executable,
            "-m",
            "hopper_bringup.launcher",
            "--profile",
            "sim",
            "--no-mission",
            "-p",
            "sim_node.time_scale:=4",  # an integer for a double is accepted
            "-p",
            f"recorder.output_dir:={out_dir}",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, **STACK_ENV},
    )
    try:
        yield proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
        release(domain)


def stack_log_tail(chars: int = 4000) -> str:
    """The end of the stack's own output (the launcher and every node), for a failure message."""
    path = STACK_LOG.get("path")
    return path.read_text(errors="replace")[-chars:] if path and path.exists() else "(no log)"


def wait_ready() -> dict[str, Any]:
    """Status until the robot is ready: 8 tries of up to 20 s each (a stack starts in ~10 s)."""
    status: dict[str, Any] = {}
    for _ in range(8):
        rc, status = hopper("--timeout", "20", "status", timeout=60)
        if rc == 0 and status["phase"] in ("idle", "locked"):
            return status
    raise AssertionError(f"the robot never got ready: {status}\n{stack_log_tail()}")


@pytest.mark.timeout(900)  # a guard on processes: ~3 min alone, 10 min under two busy loops
def test_operator_session(stack: subprocess.Popen[str]) -> None:
    status = wait_ready()
    assert stack.poll() is None
    assert "hop" in status["allowed"]
    # The cycle learns what a range hop reaches at start (a kept table, or a child builds it):
    # an operator sees it before asking for a distance.
    for _ in range(60):
        if all(math.isfinite(x) for x in status["range_reach_m"]):
            break
        time.sleep(1.0)
        rc, status = hopper("status")
    assert status["range_reach_m"] == pytest.approx([0.995, 1.359], abs=1e-3), status

    # Refusals reach the caller with a code and words.
    rc, res = hopper("hop", "--heading", "180")
    assert rc == res["error_code"] == 1, res
    assert "reachable now" in res["error_msg"]
    rc, res = hopper("hop", "--heading", "0", "--charge", "1.5")
    assert rc == 1 and "charge_level must be in [0, 1]" in res["error_msg"], res
    rc, res = hopper("release")
    assert rc == 2, res
    assert "allowed now: hop, charge, steer, self-right" in res["error_msg"]
    rc, res = hopper("reset")
    assert rc == 2, res
    rc, res = hopper("hop", "--heading", "0", "--range", "50")
    assert rc == 1 and "not reachable" in res["error_msg"], res

    # Parameters through the standard rcl_interfaces services.
    rc, res = hopper("param", "get", "cycle", "gravity_mps2")
    assert rc == 0 and res == {"gravity_mps2": pytest.approx(9.81)}
    rc, res = hopper("param", "list", "cycle")
    assert rc == 0 and "charge_timeout_s" in res["names"]
    rc, res = hopper("param", "set", "cycle", "charge_timeout_s", "100")
    assert rc == 1 and res["error_msg"], res  # read-only while running: refused with the reason

    # A hop by charge, then one by distance, then a charge, a discharge.
    rc, res = hopper("hop", "--heading", "0", "--charge", "0.6")
    assert rc == 0, res
    assert res["hop_number"] == 1 and abs(res["charge_level"] - 0.6) < 0.03
    # The foot's landing and the COM's range describe one hop (which is longer depends on the
    # takeoff angle: at 0.6 of the fitted Table 1 the hop is steep, 68 deg, and they agree).
    assert res["com_range_m"] > 0.1 and res["landing_distance_m"] > 0.1, res
    assert abs(res["landing_distance_m"] - res["com_range_m"]) < 0.5 * res["com_range_m"], res
    assert not res["spring_held"], res
    # Observed means observed: a flight time from the foot switch's edges with its resolution,
    # or NaN and why (a robot that comes to rest on its side never closes the foot switch).
    if math.isfinite(res["flight_time_s"]):
        assert 0.0 < res["flight_time_resolution_s"] <= 0.1 and res["landed_pose"] == "upright"
    else:
        assert "flight time not observed" in res["observed_note"], res
    assert res["landed_pose"] in ("upright", "fallen"), res
    assert res["righted"] == (res["landed_pose"] == "fallen"), res
    before = (res["x_m"], res["y_m"])
    rc, res = hopper("hop", "--heading", "20", "--range", "0.5")
    assert rc == 1 and "0.995 .. 1.359 m" in res["error_msg"], res  # nearer than a hop stands
    rc, status = hopper("status")
    assert status["range_reach_m"] == pytest.approx([0.995, 1.359], abs=1e-3), status
    rc, res = hopper("hop", "--heading", "20", "--range", "1.1")
    assert rc == 0, res
    # Where it stands again (tumble and righting): the planner's 5 mm and the screw's charge
    # tolerance (0.02) on a branch of 1.7 m per charge.
    moved = math.hypot(res["x_m"] - before[0], res["y_m"] - before[1])
    assert moved == pytest.approx(1.1, abs=0.04), res
    rc, res = hopper("charge", "0.3")
    assert rc == 0 and abs(res["charge_level"] - 0.3) < 0.03, res
    rc, res = hopper("discharge")
    assert rc == 0, res
    rc, status = hopper("status")
    assert status["phase"] == "idle" and status["hop_count"] == 2, status
    assert math.isfinite(status["x_m"]) and status["x_m"] > 0.5, status

    # A cancel (Ctrl-C) in CHARGE holds the spring and says so; the next hop with another
    # charge tops it up first and releases the charge asked for.
    res = cancel_in_charge()
    assert res["error_code"] == 6 and res["spring_held"], res
    held = res["held_charge_level"]
    assert 0.0 <= held < 0.9, res  # where the cancel caught the charge (0 at its start)
    rc, res = hopper("hop", "--heading", "0", "--charge", "0.9")
    assert rc == 0 and abs(res["charge_level"] - 0.9) < 0.03, res

    # Go to a point, then the dead reckoning against the simulator's ground truth.
    rc, status = hopper("status")
    goal = (status["x_m"] + 1.2, status["y_m"] + 0.3)
    rc, res = hopper("goto", f"{goal[0]}", f"{goal[1]}", "--within", "0.2")
    assert rc == 0, res
    assert math.hypot(res["x_m"] - goal[0], res["y_m"] - goal[1]) <= 0.2, res
    truth = ground_truth()
    rc, status = hopper("status")
    # Tolerance: 5 cm per hop flown (charge estimate and heading, each hop's own error).
    tol = 0.05 * status["hop_count"]
    assert math.hypot(status["x_m"] - truth[0], status["y_m"] - truth[1]) <= tol, (status, truth)
    assert stack.poll() is None


def cancel_in_charge() -> dict[str, Any]:
    proc = child(
        [*HOPPER, "hop", "--heading", "0", "--charge", "1.0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **STACK_ENV},
    )
    assert proc.stderr is not None
    for line in proc.stderr:
        if re.search(r"%\s+charge,", line):
            proc.send_signal(signal.SIGINT)
            break
    out, _ = proc.communicate(timeout=300)
    lines = [line for line in out.splitlines() if line.startswith("{")]
    assert lines, out
    return dict(json.loads(lines[-1]))


def ground_truth() -> tuple[float, float]:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "hopper_tools.cli",
            "topic",
            "echo",
            names.GROUND_TRUTH,
            "--count",
            "1",
            "--timeout",
            "60",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
        env={**os.environ, **STACK_ENV},
    )
    pose = yaml.safe_load(out.stdout.split("---")[0])["pose"]["pose"]["position"]
    return float(pose["x"]), float(pose["y"])
