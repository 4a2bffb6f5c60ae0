#!/usr/bin/env bash
# roloma set-up: Debian packages, a pinned Python 3.11 venv in .venv/, the roloma_msgs
# interfaces (CMake + pip rosidl wheels), the package itself (editable) and the converted meshes.
# Idempotent: every step is skipped when its inputs have not changed (stamps in .venv/.roloma/).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
STAMPS=$VENV/.roloma
PY=${PYTHON:-python3.11}
log() { printf '[install] %s\n' "$*"; }
hash_of() { { cat "$@" 2>/dev/null || true; } | sha256sum | cut -c1-16; }   # (missing files: skipped)
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

# 1. Debian packages: compilers/CMake for the interfaces and kernels, EGL/OSMesa for headless rendering.
DEBS="cmake ninja-build g++ libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6"
missing=""
for p in $DEBS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ]; then
    log "apt-get install$missing"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
  else
    log "missing Debian packages:$missing (run: sudo apt-get install$missing)"; exit 1
  fi
fi

# 2. The venv (Python 3.11: the ROS wheels are cp311).
if [ ! -x "$VENV/bin/python" ]; then
  command -v "$PY" >/dev/null || { log "need $PY on PATH"; exit 1; }
  log "creating $VENV"
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -c 'import sys; assert sys.version_info[:2] == (3, 11), sys.version' \
  || { log ".venv is not Python 3.11: remove it and re-run"; exit 1; }

# 3. Python dependencies (exact pins + full lock).
h=$(hash_of requirements.txt constraints.txt)
if ! stamp_ok requirements "$h"; then
  log "pip install (pinned)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check pip==24.3.1
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
  stamp_set requirements "$h"
fi

# 4. Interface packages generated with the pip rosidl wheels, installed into the venv prefix: roloma_msgs, and
#    tf2_msgs (the standard TFMessage for /tf: no wheel of it exists).
build_interfaces() {
  local NAME=$1 SRC=roloma_msgs_py/$1
  local h
  h=$(hash_of $SRC/CMakeLists.txt roloma_msgs_py/cmake/*.cmake $SRC/package.xml $SRC/msg/* $SRC/srv/* $SRC/action/* requirements.txt)
  if stamp_ok "msgs_$NAME" "$h" && "$VENV/bin/python" -c "import $NAME.msg" 2>/dev/null; then
    return 0
  fi
  log "building $NAME (CMake, ~30 s)"
  rm -rf "build/$NAME"
  mkdir -p build
  export AMENT_PREFIX_PATH=$VENV CMAKE_PREFIX_PATH=$VENV
  cmake -S $SRC -B "build/$NAME" -G Ninja -DCMAKE_PREFIX_PATH="$VENV" \
    -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$VENV/bin/python" \
    -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > "build/$NAME.log" 2>&1 \
    || { tail -30 "build/$NAME.log"; exit 1; }
  cmake --build "build/$NAME" >> "build/$NAME.log" 2>&1 || { tail -30 "build/$NAME.log"; exit 1; }
  cmake --install "build/$NAME" >> "build/$NAME.log" 2>&1 || { tail -30 "build/$NAME.log"; exit 1; }
  # Installed as <venv>/lib/python3.11/site-packages/<name>: check it imports in a fresh interpreter.
  "$VENV/bin/python" -c "import $NAME.msg" || { log "$NAME does not import"; exit 1; }
  stamp_set "msgs_$NAME" "$h"
}
build_interfaces roloma_msgs
build_interfaces tf2_msgs

# 5. The package itself (editable: config/ and models/ are read from the checkout).
h=$(hash_of setup.py setup.cfg package.xml)
if ! stamp_ok package "$h" || [ ! -x "$VENV/bin/roloma" ]; then
  log "pip install -e ."
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation --use-pep517 -e .
  stamp_set package "$h"
fi

# 6. colcon in its own venv (.venv/colcon), for a full ROS 2 install's layout and its test; pinned.
h=$(hash_of requirements-colcon.txt)
if ! stamp_ok colcon "$h" || [ ! -x "$VENV/colcon/bin/colcon" ]; then
  log "colcon (pinned, .venv/colcon)"
  "$PY" -m venv --clear "$VENV/colcon"
  "$VENV/colcon/bin/python" -m pip install -q --disable-pip-version-check pip==24.3.1
  "$VENV/colcon/bin/python" -m pip install -q --disable-pip-version-check -r requirements-colcon.txt
  stamp_set colcon "$h"
fi

# 7. The peer (Crocoddyl + mim-solvers) in its own venv (.venv/peers), for `roloma bench peers`; the file is the
#    whole lock (see its header for why a venv of its own).
h=$(hash_of requirements-peers.txt)
if ! stamp_ok peers "$h" || [ ! -x "$VENV/peers/bin/python" ]; then
  log "Crocoddyl peer (pinned, .venv/peers)"
  "$PY" -m venv --clear "$VENV/peers"
  "$VENV/peers/bin/python" -m pip install -q --disable-pip-version-check pip==24.3.1
  "$VENV/peers/bin/python" -m pip install -q --disable-pip-version-check --no-deps -r requirements-peers.txt
  stamp_set peers "$h"
fi

# 8. Generated assets (visual meshes converted from Collada), cached in .cache/roloma.
"$VENV/bin/roloma" prepare
log "ok: activate with 'source .venv/bin/activate' or call .venv/bin/roloma"
