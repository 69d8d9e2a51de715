#!/usr/bin/env bash
# Build redundant_pkm (the repository root) and pkm_msgs (msgs/) with colcon, as a
# ROS 2 workspace would, against the ROS 2 of .venv.  colcon does not look inside a
# folder it already found a package in, so both paths are passed explicitly.
#   scripts/colcon_build.sh OUT_DIR      -> OUT_DIR/{build,install,log}
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${PKM_VENV:-$ROOT/.venv}"
OUT="$(mkdir -p "${1:?usage: colcon_build.sh OUT_DIR}" && cd "$1" && pwd)"
export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
cd "$ROOT"
colcon --log-base "$OUT/log" build --paths "$ROOT" "$ROOT/msgs" \
    --build-base "$OUT/build" --install-base "$OUT/install" \
    --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF
