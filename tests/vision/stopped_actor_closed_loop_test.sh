#!/usr/bin/env bash
# Closed loop, vision chain (simulated detector): a biker rides 40 m at 5 m/s, brakes and
# stands for the rest of the run. A stopped actor must give a calm, held shot: from 4 s after
# the stop the drone's path is <= 2 m long and its speed (0.1 s samples) stays <= 0.6 m/s;
# the actor is held (honest tracked fraction >= 0.9) and nothing is hit.
# Usage: stopped_actor_closed_loop_test.sh CINEPILOT_EXE [EXTRA_FLAGS...]
set -euo pipefail
exe="$1"
shift
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
cat > "$out/stop.yaml" <<'YAML'
duration: 22
world:
  size: [120, 120, 60]
  origin: [-60, -60, 0]
  seed: 5
  random_trees: {count: 25, region: [-55, -55, 55, 55], trunk_radius: [0.2, 0.4],
                 height: [6, 12], canopy_radius: [1.0, 2.5], clearance: 6}
actor:
  kind: bicycle
  speed: 5.0
  path: [[-20, 0], [20, 0]]
  at_end: stop
drone:
  start: [-20, -7.5, 3.7]
shot: {type: right, distance: 8, tilt_deg: 20}
YAML
"$exe" --scenario "$out/stop.yaml" --out "$out/run" --quiet --no-pictures "$@"
/usr/bin/python3 - "$out/run/report.json" <<'PY'
import json, math, sys
r = json.load(open(sys.argv[1]))
drone = r["series"]["drone"]
# The actor stops when it no longer moves (truth), then 4 s for the drone to settle.
stop_t = next(b["t"] for a, b in zip(drone, drone[1:])
              if b["t"] > 1 and math.hypot(b["actor_x"] - a["actor_x"], b["actor_y"] - a["actor_y"]) < 1e-6)
after = [s for s in drone if s["t"] >= stop_t + 4.0]
steps = [(math.dist((a["x"], a["y"], a["z"]), (b["x"], b["y"], b["z"])), b["t"] - a["t"])
         for a, b in zip(after, after[1:])]
path = sum(d for d, _ in steps)
vmax = max(d / dt for d, dt in steps if dt > 0)
t = r["tracking"]["truth"]
checks = [
    ("actor stops before t = 12 s", stop_t < 12, stop_t),
    ("path after the stop + 4 s <= 2 m", path <= 2.0, "%.2f m over %.1f s" % (path, after[-1]["t"] - after[0]["t"])),
    ("speed after the stop + 4 s <= 0.6 m/s", vmax <= 0.6, "%.3f m/s" % vmax),
    ("honest tracked fraction >= 0.9", t["tracked_fraction"] >= 0.9, t["tracked_fraction"]),
    ("0 collisions", r["collisions"] == 0, r["collisions"]),
]
ok = True
for name, passed, value in checks:
    print("%-40s %s (%s)" % (name, "ok" if passed else "FAILED", value))
    ok = ok and passed
sys.exit(0 if ok else 1)
PY
