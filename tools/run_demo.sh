#!/usr/bin/env bash
# Build the cinepilot executable and run the built-in default scenario in simulation.
# Results land in ./cinepilot-out/ (report.json, topdown.png, timeline.png).
# Usage: tools/run_demo.sh [cinepilot flags...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${CINEPILOT_BUILD_DIR:-$root/build}"
jobs="${CINEPILOT_JOBS:-$(nproc)}"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCINEPILOT_BUILD_TESTS=OFF -DCINEPILOT_BUILD_BENCHMARKS=OFF -DCINEPILOT_BUILD_APP=ON >/dev/null
cmake --build "$build" -j "$jobs" --target cinepilot
exec "$build/src/app/cinepilot" "$@"
