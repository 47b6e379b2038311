#!/usr/bin/env bash
# Configure, build what the tests need (no benchmarks) and run every ctest suite.
# Usage: tools/run_tests.sh [extra ctest args]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${CINEPILOT_TEST_BUILD_DIR:-$root/build-tests}"
jobs="${CINEPILOT_JOBS:-$(nproc)}"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCINEPILOT_BUILD_TESTS=ON -DCINEPILOT_BUILD_BENCHMARKS=OFF -DCINEPILOT_BUILD_APP=ON
cmake --build "$build" -j "$jobs"
ctest --test-dir "$build" --output-on-failure -j "$jobs" "$@"
