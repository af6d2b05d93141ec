"""The README's operator path, literally: `make run HOPS=0` in one process group, then a fresh
shell that sources env.sh and uses `hopper`, with no ROS domain in its environment. The two must
meet on one domain with nothing typed by hand (issue: a second shell found no robot).

The stack's "where am I" files go to a directory of this test's (HOPPER_STACK_DIR), so a
developer's own operator stack in this checkout is neither found nor disturbed; the domain is
never given to either process.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from _procs import child

ROOT = Path(__file__).resolve().parents[2]
#: What a new shell has: no ROS domain, no workspace; the machine's PATH and home.
DOMAIN_VARS = (
    "ROS_DOMAIN_ID",
    "HOPPER_DOMAIN_ID",
    "HOPPER_ENV_DOMAIN",
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
)


def readme_command(prefix: str) -> str:
    """The README's operator command that starts with ``prefix`` (its comment cut off): the
    test runs what the README says, so the two cannot disagree."""
    for line in (ROOT / "README.md").read_text(encoding="utf-8").splitlines():
        if line.startswith(prefix):
            return line.split("#", 1)[0].strip()
    raise AssertionError(f"README.md has no line starting {prefix!r}")


def fresh_env(stack_dir: Path) -> dict[str, str]:
    keep = ("HOME", "PATH", "TMPDIR", "LANG", "USER")
    env = {k: os.environ[k] for k in keep if k in os.environ}
    env["HOPPER_STACK_DIR"] = str(stack_dir)
    return env


def shell(script: str, env: dict[str, str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["bash", "-c", script],
        check=False,
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@pytest.fixture
def operator_stack(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str], Path, Path]]:
    stack_dir = tmp_path / "stack"
    log = tmp_path / "run.log"
    env = fresh_env(stack_dir)
    assert not set(DOMAIN_VARS) & set(env)
    with log.open("w") as out:
        proc = child(
            ["make", "run", "HOPS=0"],
            cwd=ROOT,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,  # its own process group: the test stops it whole
        )
    try:
        yield proc, stack_dir, log
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=30)


@pytest.mark.timeout(900)  # ~1 min alone; the guard is for a loaded machine
def test_a_second_shell_that_follows_the_readme_reaches_the_stack(
    operator_stack: tuple[subprocess.Popen[str], Path, Path],
) -> None:
    proc, stack_dir, log = operator_stack
    env = fresh_env(stack_dir)
    # `make run` prints, once, the exact line for the second shell.
    deadline = time.monotonic() + 600
    lines: list[str] = []
    while time.monotonic() < deadline and proc.poll() is None:
        lines = [
            ln for ln in log.read_text().splitlines() if ln.startswith("run: in a second shell:")
        ]
        if lines:
            break
        time.sleep(0.5)
    assert len(lines) == 1, log.read_text()[-3000:]
    second = lines[0].removeprefix("run: in a second shell: ")
    assert second == f"source {ROOT}/env.sh && hopper status", second
    # The robot needs a few seconds to come up (UNKNOWN until its inputs are in): ask as an
    # operator would, until it answers ready.
    status: dict[str, object] = {}
    while time.monotonic() < deadline and proc.poll() is None:
        r = shell("source env.sh && hopper status --json --timeout 10", env, 120)
        if r.returncode == 0:
            status = json.loads(r.stdout.splitlines()[-1])
            if status["phase"] == "idle":
                break
        time.sleep(1.0)
    assert status.get("phase") == "idle", (status, log.read_text()[-3000:])

    # The literal commands of the issue, in a fresh shell with no domain in its environment.
    hop = readme_command("hopper hop --range")
    want_m = float(hop.split("--range")[1].split()[0])
    assert "--json" in hop, hop
    r = shell(f"source env.sh; hopper status; {hop}", env, 600)
    assert r.returncode == 0, (r.stdout, r.stderr, log.read_text()[-3000:])
    text, answer = r.stdout.splitlines()[0], json.loads(r.stdout.splitlines()[-1])
    assert text.startswith("idle") and "allowed now: hop" in r.stdout, r.stdout
    assert answer["error_code"] == 0 and answer["hop_number"] == 1, answer
    # The range is where the robot stands again (tumble and righting), from the start: to the
    # planner's 5 mm and the screw's charge tolerance (0.02) on a branch of 1.7 m per charge.
    assert math.hypot(answer["x_m"], answer["y_m"]) == pytest.approx(want_m, abs=0.04), answer
    # What it calls observed was observed, or says why not; how it landed and whether it was
    # righted are two answers.
    assert answer["landed_pose"] in ("upright", "fallen"), answer
    if answer["landed_pose"] == "fallen":
        assert answer["righted"] and answer["flight_time_s"] != answer["flight_time_s"], answer
        assert "not observed" in answer["observed_note"], answer
    # The run's own domain is what the shell found (written by the run, read by env.sh).
    domain = (stack_dir / "domain").read_text().strip()
    r = shell("source env.sh; echo $ROS_DOMAIN_ID", env, 60)
    assert r.stdout.strip() == domain, (r.stdout, domain)
    assert proc.poll() is None, log.read_text()[-3000:]
