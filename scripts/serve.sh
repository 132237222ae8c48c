#!/usr/bin/env bash
# Starts the server: installs missing Debian packages, builds `hri` (Release) if needed, then
# runs `hri serve` with any arguments given (defaults: log ./var/hri.db, http://127.0.0.1:8080).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
build_dir=${HRI_BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build_dir" -j"$(nproc)" --target hri
exec "$build_dir/server/hri" serve "$@"
