#!/usr/bin/env bash
# Set up robustness_ros in a project-local environment and run a job in it.
#
#   ./run.sh demo     set up, then run the main job (MinRad demo over DDS on the default experiment)
#   ./run.sh test     set up, then run the whole test suite
#   ./run.sh test-under-load [ARGS]  the same with every core kept busy (what a loaded CI machine does)
#   ./run.sh setup    only set up (idempotent: a second run with nothing changed takes seconds)
#   ./run.sh lock     after changing requirements.in: install it and re-pin requirements.lock
#   ./run.sh shell    a shell with the environment sourced
#   ./run.sh -- CMD   run CMD inside the environment (e.g. ./run.sh -- robustness experiments)
#
# Needs only CPython 3.11, gcc and cmake; everything else comes from the package index,
# pinned by requirements.lock, into .venv/. The interface package is built with cmake
# and installed into the same prefix, so .venv is also the ament prefix.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="$ROOT/.venv"
STAMPS="$VENV/.stamps"

log() { printf '[setup] %s\n' "$*" >&2; }

find_python() {
  for py in "${PYTHON:-}" python3.11 python3; do
    [ -n "$py" ] || continue
    if command -v "$py" >/dev/null 2>&1 && "$py" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      command -v "$py"; return 0
    fi
  done
  echo "robustness_ros needs CPython 3.11 (the ROS 2 Jazzy wheels are built for it); set PYTHON=/path/to/python3.11" >&2
  return 1
}

# stamp NAME FILES...: true when FILES changed since the last "stamp_write NAME".
digest() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }
stale() { local name=$1; shift; [ "$(cat "$STAMPS/$name" 2>/dev/null)" != "$(digest "$@")" ]; }
stamp_write() { local name=$1; shift; mkdir -p "$STAMPS"; digest "$@" > "$STAMPS/$name"; }

# pip_install WHAT ARGS...: pip install quietly; on failure show the end of its log and stop.
pip_install() {
  local what=$1; shift
  if ! "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$@" > "$VENV/pip.log" 2>&1; then
    grep -v "^WARNING: Location" "$VENV/pip.log" | tail -n 20 >&2
    log "installing $what failed (full log: $VENV/pip.log)"; exit 1
  fi
}

# build_interfaces NAME DIR: build a rosidl interface package with cmake into the venv prefix.
build_interfaces() {
  local name=$1 src=$2 build="$ROOT/build/$1"
  log "building $name"
  rm -rf "$build"; mkdir -p "$build"
  if ! { cmake -S "$src" -B "$build" -DCMAKE_INSTALL_PREFIX="$VENV" \
           -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF \
         && cmake --build "$build" -j "$(nproc)" && cmake --install "$build"; } > "$build/build.log" 2>&1; then
    tail -n 40 "$build/build.log" >&2; log "$name build failed, full log: $build/build.log"; exit 1
  fi
}

# install_share: the data files setup.py's data_files install (ament index marker, package.xml,
# config, urdf, launch), copied into the prefix as real files. An editable install leaves them in
# the source tree; ros2 launch finds launch files by walking share/robustness_ros with os.walk,
# which does not follow a linked folder, so no folder here is a link. Experiments and URDFs are
# read from the source tree first (core/model/experiment.py), so edits to them apply at once; an
# edited launch or parameter file reaches share/ at the next ./run.sh. Each file is replaced
# atomically (copy, then rename) and only when something changed: a node or test reading share/
# meanwhile never finds a file missing.
share_files() { (cd "$ROOT" && ls package.xml config/*.yaml config/ros/*.yaml urdf/*.urdf launch/*.launch.py); }
install_share() {
  local share="$VENV/share/robustness_ros" index="$VENV/share/ament_index/resource_index/packages"
  local files; files=$(share_files)
  # shellcheck disable=SC2086
  stale share $(cd "$ROOT" && echo $files | xargs -n1 realpath) || [ ! -f "$index/robustness_ros" ] || return 0
  for dir in "$share" "$share"/*; do [ -L "$dir" ] && rm -f "$dir"; done  # links left by older set-ups
  mkdir -p "$index" "$share/config/ros" "$share/urdf" "$share/launch"
  local f
  for f in $files; do cp "$ROOT/$f" "$share/$f.new" && mv -f "$share/$f.new" "$share/$f"; done
  (cd "$share" && find . -type f | sed 's|^\./||') | while read -r f; do
    grep -qxF "$f" <<< "$files" || rm -f "$share/$f"  # removed from the source tree
  done
  [ -f "$index/robustness_ros" ] && [ ! -L "$index/robustness_ros" ] || { rm -f "$index/robustness_ros"; cp "$ROOT/resource/robustness_ros" "$index/robustness_ros"; }
  # shellcheck disable=SC2086
  stamp_write share $(cd "$ROOT" && echo $files | xargs -n1 realpath)
}

setup() {
  local t0=$SECONDS
  # one set-up at a time (parallel test runs, several shells)
  mkdir -p "$ROOT/build"
  exec 9>"$ROOT/build/.setup.lock"
  flock 9
  if [ ! -x "$VENV/bin/python" ]; then
    local py; py=$(find_python)
    log "creating $VENV with $py"
    "$py" -m venv "$VENV"
  fi
  local lock="$ROOT/requirements.lock"
  if stale packages "$lock"; then
    log "installing pinned packages from requirements.lock"
    pip_install "the pinned packages" -r "$lock"
    "$VENV/bin/python" -m pip check >/dev/null || { "$VENV/bin/python" -m pip check >&2; exit 1; }
    stamp_write packages "$lock"
  fi
  # shellcheck source=env.sh
  source "$ROOT/env.sh"
  local ifaces=("$ROOT"/robustness_interfaces/package.xml "$ROOT"/robustness_interfaces/CMakeLists.txt "$ROOT"/robustness_interfaces/*/*)
  if stale interfaces "${ifaces[@]}" "$lock"; then
    build_interfaces robustness_interfaces "$ROOT/robustness_interfaces"
    stamp_write interfaces "${ifaces[@]}" "$lock"
  fi
  # tf2_msgs (for /tf) is not in the Python package index: build the stand-in in vendor/
  # unless a tf2_msgs from outside .venv is importable (a sourced ROS install)
  local tf2=("$ROOT"/vendor/tf2_msgs/package.xml "$ROOT"/vendor/tf2_msgs/CMakeLists.txt "$ROOT"/vendor/tf2_msgs/msg/*)
  if stale tf2_msgs "${tf2[@]}" "$lock"; then
    if ! (cd / && "$VENV/bin/python" -c "import sys, tf2_msgs; sys.exit(tf2_msgs.__file__.startswith(sys.prefix))" \
          2>/dev/null); then
      build_interfaces tf2_msgs "$ROOT/vendor/tf2_msgs"
    fi
    stamp_write tf2_msgs "${tf2[@]}" "$lock"
  fi
  if stale package "$ROOT/setup.py" "$ROOT/setup.cfg" "$ROOT/package.xml" "$lock"; then
    log "installing robustness_ros (editable)"
    pip_install robustness_ros --no-deps --no-build-isolation -e "$ROOT"
    stamp_write package "$ROOT/setup.py" "$ROOT/setup.cfg" "$ROOT/package.xml" "$lock"
  fi
  install_share
  flock -u 9
  log "environment ready in $((SECONDS - t0)) s ($VENV)"
}

# Rewrite requirements.lock from .venv: every package pip installed, pinned (the egg-info
# records that the ROS wheels and the interface build leave are not index packages).
freeze_lock() {
  { echo "# Pinned by: ./run.sh lock (from .venv after installing requirements.in); install with pip -r"
    "$VENV/bin/python" - <<'PY'
import importlib.metadata as md
pins = {}
for dist in md.distributions():
    name = dist.metadata["Name"]
    if (dist.read_text("INSTALLER") or "").strip() == "pip" and name.lower() not in ("pip", "robustness-ros"):
        pins[name.lower()] = f"{name}=={dist.version}"
print("\n".join(pins[k] for k in sorted(pins)))
PY
  } > "$ROOT/requirements.lock.new" && mv "$ROOT/requirements.lock.new" "$ROOT/requirements.lock"
  log "wrote requirements.lock ($(grep -vc '^#' "$ROOT/requirements.lock") packages)"
}

# Under load: one CPU hog per core at normal priority (it competes with the tests, as another
# job on a shared machine would). Each hog is a shell loop of builtins that ends by itself when
# this script is gone or after LOAD_MAX_SECONDS (default 5400, CI's limit), whichever comes first;
# the script also ends them when the tests end. LOAD_PROCS overrides the number (default: cores).
HOGS=()
hogs_start() {
  local n=${LOAD_PROCS:-$(nproc)} max=${LOAD_MAX_SECONDS:-5400}
  for _ in $(seq "$n"); do
    timeout "$max" sh -c 'while kill -0 "$1" 2>/dev/null; do :; done' hog "$$" &
    HOGS+=($!)
  done
  log "under load: $n CPU hogs at normal priority (pids ${HOGS[*]}; each stops after ${max} s at most)"
}
hogs_stop() {  # never fails: the killed hogs' status (143) is not the suite's
  if [ ${#HOGS[@]} -gt 0 ]; then kill "${HOGS[@]}" 2>/dev/null || true; wait "${HOGS[@]}" 2>/dev/null || true; fi
  HOGS=()
}
test_under_load() {
  setup; cd "$ROOT"
  trap hogs_stop EXIT; trap 'exit 130' INT; trap 'exit 143' TERM
  hogs_start
  local rc=0
  "$VENV/bin/python" -m pytest "$@" || rc=$?
  hogs_stop
  return "$rc"
}

cmd=${1:-demo}; shift || true
case "$cmd" in
  setup) setup ;;
  lock) pip_install requirements.in -r "$ROOT/requirements.in" && freeze_lock ;;
  demo) setup; exec "$VENV/bin/python" -m robustness_ros.demo "$@" ;;
  test) setup; cd "$ROOT"; exec "$VENV/bin/python" -m pytest "$@" ;;
  test-under-load) test_under_load "$@" ;;
  shell) setup; exec bash --rcfile <(echo "source '$ROOT/env.sh'; PS1='(robustness_ros) \w\$ '") -i ;;
  --) setup; exec "$@" ;;
  *) sed -n '2,13p' "$0"; exit 2 ;;
esac
