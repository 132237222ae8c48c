#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan+UBSan, build-fuzz/) and runs each for SECONDS
# (default 60) from the seed corpus in tests/fuzz/corpus/<target> (findings are kept in
# build-fuzz/corpus/<target>; a crash leaves its input in build-fuzz/). Not part of scripts/test.sh.
#   scripts/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
scripts/install-deps.sh
cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=Release \
  -DHRI_BUILD_FUZZERS=ON -DHRI_BUILD_TESTS=OFF -DHRI_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target fuzz_event_json fuzz_http_request
for t in fuzz_event_json fuzz_http_request; do
  name=${t#fuzz_}
  mkdir -p "build-fuzz/corpus/$name"
  echo "== $t for ${seconds}s"
  (cd build-fuzz && "tests/fuzz/$t" -max_total_time="$seconds" -max_len=4096 -print_final_stats=1 \
    "corpus/$name" "../tests/fuzz/corpus/$name")
done
