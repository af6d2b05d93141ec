#!/usr/bin/env bash
# One idempotent setup step: venv, pinned wheels, the wheels' CMake fix-up, colcon build, env file.
# A second run with nothing changed only compares hashes and finishes in seconds.
set -euo pipefail


ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STATE="$VENV/.hopper"
if [ -n "${HOPPER_PYTHON:-}" ]; then PYTHON="$HOPPER_PYTHON"; else PYTHON=python3.11; fi

# One setup at a time per checkout (several shells or agents may call it).
mkdir -p "$ROOT/.venv"
exec 9>"$ROOT/.venv/.setup.lock"
flock 9

die() { echo "setup: ERROR: $*" >&2; exit 1; }
say() { echo "setup: $*"; }

# --- what the machine must already have -------------------------------------------------
if [ -z "${HOPPER_PYTHON:-}" ] && ! command -v "$PYTHON" >/dev/null 2>&1; then PYTHON=python3; fi
command -v "$PYTHON" >/dev/null 2>&1 || die "no Python found (${PYTHON}); install Python 3.11 (the ROS 2 Kilted wheels are cp311 only)"
pyver="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
[ "$pyver" = "3.11" ] || die "Python 3.11 is required (the ROS 2 Kilted wheels are cp311), found $pyver at $(command -v "$PYTHON"); set HOPPER_PYTHON=/path/to/python3.11"
"$PYTHON" -c 'import venv, ensurepip' 2>/dev/null || die "Python $pyver has no venv/ensurepip (Debian: apt-get install python3.11-venv)"
"$PYTHON" -c 'import sysconfig, os, sys; sys.exit(0 if os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")) else 1)' \
  || die "Python headers (Python.h) are missing (Debian: apt-get install python3.11-dev)"
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || die "no C compiler (Debian: apt-get install build-essential)"
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || die "no C++ compiler (Debian: apt-get install g++)"
command -v cmake >/dev/null 2>&1 || die "cmake is missing (Debian: apt-get install cmake)"
command -v make >/dev/null 2>&1 || die "make is missing (Debian: apt-get install make)"

hash_of() { cat "$@" | sha256sum | cut -d' ' -f1; }

# --- venv and pinned packages ------------------------------------------------------------
if [ ! -x "$VENV/bin/python" ] || [ ! -x "$VENV/bin/pip" ]; then
  say "creating venv at $VENV"
  "$PYTHON" -m venv "$VENV"
fi
mkdir -p "$STATE"
req_hash="$(hash_of "$ROOT"/requirements/*.txt "$ROOT/src/hopper_core/pyproject.toml")"
if [ "$(cat "$STATE/requirements.sha" 2>/dev/null)" != "$req_hash" ]; then
  say "installing pinned ROS 2 Kilted wheels and Python packages (about a minute the first time)"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check \
    -c "$ROOT/requirements/constraints.txt" \
    -r "$ROOT/requirements/ros.txt" -r "$ROOT/requirements/python.txt" 2> >(grep -v "^WARNING: Location" >&2) \
    || die "pip install failed (see above)"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
    -e "$ROOT/src/hopper_core" 2> >(grep -v "^WARNING: Location" >&2) || die "installing hopper_core failed"
  "$VENV/bin/python" "$ROOT/scripts/fix_wheel_cmake.py" || die "CMake path fix-up failed"
  echo "$req_hash" > "$STATE/requirements.sha"
  rm -f "$STATE/build.sha"
else
  say "packages up to date"
fi

# --- colcon build ---------------------------------------------------------------------------
PKGS=(hopper_msgs src/hopper_ros hopper_control hopper_sim hopper_bringup hopper_tools)
build_hash="$(cd "$ROOT" && find "${PKGS[@]}" -type f -not -name '*.pyc' -not -path '*/__pycache__/*' -not -path '*.egg-info/*' -print0 \
  | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$STATE/build.sha" 2>/dev/null)" != "$build_hash" ] || [ ! -f "$ROOT/install/setup.bash" ]; then
  say "colcon build (${PKGS[*]})"
  (
    cd "$ROOT"
    # shellcheck disable=SC1091
    source "$VENV/bin/activate"
    export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV"
    colcon --log-base "$ROOT/log" build --base-paths "${PKGS[@]}" --symlink-install \
      --event-handlers console_cohesion- summary+ \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF
  ) || die "colcon build failed (logs in $ROOT/log/latest_build)"
  echo "$build_hash" > "$STATE/build.sha"
else
  say "workspace build up to date"
fi

# --- the takeoff kernel's JIT cache ----------------------------------------------------------
# numba compiles the integrator on first use (about 25 s) and caches it next to the sources;
# compiling here keeps that out of the first hop, the first test and the benchmark.
jit_hash="$(cd "$ROOT/src/hopper_core/hopper_core" && cat dynamics/*.py mechanism/*.py | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$STATE/jit.sha" 2>/dev/null)" != "$jit_hash" ]; then
  say "compiling the takeoff kernel (numba, cached on disk; about half a minute once)"
  "$VENV/bin/python" -c "from hopper_core.dynamics import simulate_hop; from hopper_core.params import load_params; simulate_hop(load_params())" \
    || die "the takeoff kernel does not compile or run (see above)"
  # The landing model's rest table for the cycle's defaults (what a range hop is planned by),
  # kept where the cycle reads it: built once here (5-10 s), not in each stack's first minute.
  say "building the rest table for the cycle's defaults (the landing model, 37 landings)"
  "$VENV/bin/python" -c "import os; from hopper_core.cycle.supervisor import SupervisorConfig as C; from hopper_core.dynamics.rest_plan import rest_table; from hopper_core.params import load_params; c = C(); rest_table(load_params(), c.gravity_mps2, c.mu_s, c.mu_d, cache_dir=os.path.expanduser(c.rest_table_dir))" \
    || die "the landing model's rest table does not build (see above)"
  echo "$jit_hash" > "$STATE/jit.sha"
fi

bash "$ROOT/scripts/setup_firmware.sh" || die "board firmware toolchain or build failed (see above)"

# --- the env file ---------------------------------------------------------------------------
# Domain: one per checkout, so every shell of this checkout finds the robot it started. While a
# stack of this checkout runs (`make run`), it holds <stack dir>/lock and has written the domain
# it claimed to <stack dir>/domain: env.sh takes that one, so a second shell reaches the running
# stack whatever domain it got. Otherwise the checkout's own default (stable per checkout, so two
# checkouts on one machine do not hear each other). HOPPER_DOMAIN_ID set by hand wins. Tests and
# CI claim their own domains (scripts/ros_env.sh, tests/_domains.py).
domain_default=$(( ( $(printf '%s' "$ROOT" | cksum | cut -d' ' -f1) % 100 ) + 1 ))
cat > "$ROOT/env.sh" <<ENV
# Generated by scripts/setup.sh: source it to use the hopper workspace.
# shellcheck disable=SC1091
source "$VENV/bin/activate"
export AMENT_PREFIX_PATH="$VENV\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}"
source "$ROOT/install/setup.bash"
# Discovery stays on this machine unless the caller asked otherwise on purpose (robot deployment).
export ROS_AUTOMATIC_DISCOVERY_RANGE="\${HOPPER_DISCOVERY_RANGE:-LOCALHOST}"
export HOPPER_CHECKOUT_DOMAIN=$domain_default
export HOPPER_STACK_DIR="\${HOPPER_STACK_DIR:-$ROOT/.hopper-stack}"
# The development keys \`make run\` creates there (docs/authorisation.md): the stack's nodes
# and the hopper command sign and check with them. A robot sets its own key files instead.
export HOPPER_AUTH_DIR="\${HOPPER_AUTH_DIR:-\$HOPPER_STACK_DIR/auth}"
_hopper_running="\$(cat "\$HOPPER_STACK_DIR/domain" 2>/dev/null || true)"
case "\$_hopper_running" in ''|*[!0-9]*) _hopper_running="" ;; esac
if [ -n "\${HOPPER_DOMAIN_ID:-}" ]; then
  export ROS_DOMAIN_ID="\$HOPPER_DOMAIN_ID"
elif [ -n "\$_hopper_running" ] && ! flock -n "\$HOPPER_STACK_DIR/lock" true 2>/dev/null; then
  export ROS_DOMAIN_ID="\$_hopper_running"   # the stack of this checkout that is up now
else
  export ROS_DOMAIN_ID=$domain_default
fi
unset _hopper_running
# What env.sh chose (the hopper command re-resolves a domain that came from here).
export HOPPER_ENV_DOMAIN="\$ROS_DOMAIN_ID"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export MPLBACKEND=Agg
ENV
say "ready: source $ROOT/env.sh (ROS_DOMAIN_ID default $domain_default, discovery LOCALHOST)"

# --- the operator's `hopper` command on the venv's PATH ---------------------------------------
# A domain the caller set by hand (or a test's) is kept; one that env.sh chose is chosen again,
# so a shell opened before `make run` still reaches the stack it started. Likewise the
# discovery range.
cat > "$VENV/bin/hopper" <<HOPPER
#!/usr/bin/env bash
d="\${ROS_DOMAIN_ID:-}"; r="\${ROS_AUTOMATIC_DISCOVERY_RANGE:-}"
[ -n "\$d" ] && [ "\$d" = "\${HOPPER_ENV_DOMAIN:-}" ] && d=""
# shellcheck disable=SC1091
source "$ROOT/env.sh"
[ -n "\$d" ] && export ROS_DOMAIN_ID="\$d"
[ -n "\$r" ] && export ROS_AUTOMATIC_DISCOVERY_RANGE="\$r"
exec python -m hopper_tools.cli "\$@"
HOPPER
chmod +x "$VENV/bin/hopper"
