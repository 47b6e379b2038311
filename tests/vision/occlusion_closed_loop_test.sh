#!/usr/bin/env bash
# Closed loop, vision chain (simulated detector): a person walks a straight line past two trunks
# that stand between it and the drone filming its left side, so the actor passes behind each
# trunk for a fraction of a second. KCF / CSRT then slide onto the ground beside the trunk and
# keep reporting success; the box must not be used as a sighting once no detection confirms it
# (vision.measurement_max_unconfirmed_s), so the filter coasts through the occlusion and the
# actor is found again where it re-appears. Before that rule: honest tracked fraction 0.77,
# wrong target 9 %, actor RMSE 2.9 m; with it 0.975, 1.7 %, 0.33 m (docs/vision.md).
# Runs in SOURCE_DIR so that the simulator draws the photo actor (models/sim_assets, made by
# tools/setup.sh), the rendering a user gets; without the photos it draws the procedural figure,
# on which these numbers were not measured, so the test is skipped (exit 77).
# Usage: occlusion_closed_loop_test.sh CINEPILOT_EXE SOURCE_DIR [EXTRA_FLAGS...]
set -euo pipefail
exe="$(realpath "$1")"
src="$2"
shift 2
cd "$src"
if [[ ! -f models/sim_assets/actors.txt ]]; then
  echo "SKIP: actor photo cut-outs models/sim_assets missing (bash tools/setup.sh)"
  exit 77
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
cat > "$out/occlusion.yaml" <<'YAML'
duration: 16
world:
  size: [120, 120, 60]
  origin: [-60, -60, 0]
  seed: 3
  obstacles:
    - {type: cylinder, center: [8, 3.5], radius: 0.6, height: 12}
    - {type: cylinder, center: [20, 3.0], radius: 0.5, height: 12}
actor:
  kind: person
  speed: 2.5
  path: [[-10, 0], [40, 0]]
  at_end: stop
drone:
  start: [-10, 8, 3.7]
shot: {type: left, distance: 8, tilt_deg: 20}
YAML
"$exe" --scenario "$out/occlusion.yaml" --out "$out/run" --quiet --no-pictures "$@"
/usr/bin/python3 - "$out/run/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
t = r["tracking"]["truth"]
checks = [
    ("honest tracked fraction >= 0.9", t["tracked_fraction"] >= 0.9, t["tracked_fraction"]),
    ("wrong-target fraction <= 0.05", t["wrong_target_fraction"] <= 0.05, t["wrong_target_fraction"]),
    ("actor RMSE <= 1 m", r["actor_position_rmse_m"] <= 1.0, r["actor_position_rmse_m"]),
    ("longest loss <= 1 s", t["longest_loss_s"] <= 1.0, t["longest_loss_s"]),
    ("0 collisions", r["collisions"] == 0, r["collisions"]),
]
ok = True
for name, passed, value in checks:
    print(("PASS " if passed else "FAIL ") + name + ": " + str(value))
    ok = ok and passed
sys.exit(0 if ok else 1)
PY
