#!/usr/bin/env bash
# Runs every test: installs missing Debian packages, builds (Release, warnings as errors) and
# runs the whole ctest suite. `scripts/test.sh --asan` does the same in an ASan+UBSan build
# (build-asan/). Extra arguments after the flags go to ctest (e.g. -R storage).
set -euo pipefail
cd "$(dirname "$0")/.."

build_type=Release
build_dir=${HRI_BUILD_DIR:-build}
werror=ON
if [ "${1:-}" = "--asan" ]; then
  build_type=Asan
  build_dir=${HRI_BUILD_DIR:-build-asan}
  # GCC 12's flow analysis under -fsanitize reports false maybe-uninitialized warnings inside
  # libstdc++ (std::regex, std::function): this build checks behaviour at run time, not warnings.
  werror=OFF
  shift
fi

scripts/install-deps.sh
jobs=$(nproc)
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE="$build_type" -DHRI_WARNINGS_AS_ERRORS=$werror >/dev/null
cmake --build "$build_dir" -j"$jobs"
if [ "$build_type" = Asan ]; then
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
fi
ctest --test-dir "$build_dir" --output-on-failure -j"$jobs" "$@"
