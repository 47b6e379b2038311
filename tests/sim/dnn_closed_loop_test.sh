#!/usr/bin/env bash
# The closed loop with the real detector: `cinepilot --detector dnn` (NanoDet through OpenCV
# DNN) on a short stretch of the default scenario, whose camera draws the actor from photo
# cut-outs. Asserts that the real detector's boxes carry the loop: the tracked box overlaps
# the truth in >= 90 % of frames (report `tracking.truth.tracked_fraction`, IoU >= 0.1) with a
# median IoU >= 0.5, the actor's position error RMSE <= 1.0 m, no collision, and the detector
# ran (NanoDet, >= 1 call per 3 frames).
# Usage: dnn_closed_loop_test.sh CINEPILOT_EXE SOURCE_DIR [SECONDS]; exit 77 = skipped.
set -euo pipefail
exe="$1"
src="$2"
secs="${3:-6}"
cd "$src"
if [[ ! -f models/nanodet_m416_coco.onnx ]]; then
  echo "SKIP: detector model models/nanodet_m416_coco.onnx missing (bash tools/models/fetch_models.sh)"
  exit 77
fi
if [[ ! -f models/sim_assets/actors.txt ]]; then
  echo "SKIP: actor photo cut-outs models/sim_assets missing (bash tools/setup.sh)"
  exit 77
fi
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
"$exe" --detector dnn --duration "$secs" --out "$out" --quiet
/usr/bin/python3 - "$out/report.json" <<'PY'
import json, statistics, sys
r = json.load(open(sys.argv[1]))
frames = r["series"]["actor"]
ious = [f.get("iou", 0.0) or 0.0 for f in frames]
t = r["tracking"]["truth"]
det = r["modules"]["detection"]
checks = [
    ("detector is nanodet", r["mode"]["detector"] == "nanodet", r["mode"]["detector"]),
    ("detector calls >= frames / 3", det["count"] >= len(frames) / 3, "%d calls, %d frames" % (det["count"], len(frames))),
    ("tracked fraction >= 0.9", t["tracked_fraction"] >= 0.9, t["tracked_fraction"]),
    ("median IoU with the truth >= 0.5", statistics.median(ious) >= 0.5, statistics.median(ious)),
    ("actor RMSE <= 1.0 m", r["actor_position_rmse_m"] <= 1.0, r["actor_position_rmse_m"]),
    ("0 collisions", r["collisions"] == 0, r["collisions"]),
]
ok = True
for name, passed, value in checks:
    print("%-34s %s (%s)" % (name, "ok" if passed else "FAILED", value))
    ok = ok and passed
sys.exit(0 if ok else 1)
PY
