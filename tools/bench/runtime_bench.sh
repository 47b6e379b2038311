#!/usr/bin/env bash
# Runtime benchmark (not a test): runs the cinepilot executable in lock-step mode on each
# scenario with every module on (online map, vision chain) and prints one JSON object with
# the real-time factor, per-module medians and the safety figures from each report.json.
# Usage: tools/bench/runtime_bench.sh [--duration S] [scenario.yaml ...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
exe="${CINEPILOT_EXE:-$root/build/src/app/cinepilot}"
duration=""
if [ "${1:-}" = "--duration" ]; then duration="--duration $2"; shift 2; fi
scenarios=("$@")
if [ "${#scenarios[@]}" -eq 0 ]; then scenarios=("$root"/config/scenarios/*.yaml); fi
[ -x "$exe" ] || { echo "runtime_bench: build cinepilot first (bash tools/run_demo.sh --help)" >&2; exit 2; }
out="$(mktemp -d)"
echo "{" ; first=1
for s in "${scenarios[@]}"; do
  name="$(basename "$s" .yaml)"
  echo "runtime_bench: $name ..." >&2
  # shellcheck disable=SC2086
  "$exe" --scenario "$s" $duration --quiet --no-pictures --out "$out/$name" >&2
  [ $first -eq 1 ] || echo ","
  first=0
  /usr/bin/python3 - "$name" "$out/$name/report.json" <<'PY'
import json, sys
name, path = sys.argv[1], sys.argv[2]
r = json.load(open(path))
keep = {k: r[k] for k in ["duration_s", "wall_time_s", "realtime_factor", "plans", "collisions",
                          "min_clearance_m", "occluded_fraction", "actor_position_rmse_m",
                          "mean_distance_to_ideal_viewpoint_m", "peak_rss_mb"]}
keep["module_median_ms"] = {m: v["median"] for m, v in r["modules"].items()}
print(f'  "{name}": ' + json.dumps(keep), end="")
PY
done
echo ""; echo "}"
rm -rf "$out"
