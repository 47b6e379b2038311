#!/usr/bin/env bash
# The cinepilot evaluation in one command: Bonatti et al. (IROS 2019) Table I, Table II and the
# localisation experiment, reproduced on the built-in simulator (docs/evaluation.md).
#
#   tools/eval/run_eval.sh [--quick] [--out DIR] [--jobs N] [--bin PATH] [other eval.py flags]
#
#   full (default): every scenario in config/scenarios/ (except localization_*) under four 140 s
#                   lock-step conditions, one --detector dnn run of default.yaml for Table I, and
#                   the two localisation scenarios; writes docs/eval/ and docs/evaluation.md.
#   --quick:        default.yaml only, 10 s per condition, into a new temp dir (never docs/);
#                   for ctest (label eval) and CI.
#   --dnn [FILE]:   only the real-detector configuration: one full-length --detector dnn run
#                   (NanoDet on the simulator's photo actor) of FILE (default
#                   config/scenarios/default.yaml) into --out DIR (default a new temp dir);
#                   prints the issue-11 bar (tracked >= 90 %, RMSE <= 1.0 m, 0 collisions,
#                   real-time factor) and the process CPU time per simulated second.
#
# The executable: --bin PATH, else $CINEPILOT_BIN, else build/src/app/cinepilot, configured and
# built first like tools/run_demo.sh does ($CINEPILOT_BUILD_DIR overrides build/). Plots need
# /usr/bin/python3 with Debian's python3-matplotlib and python3-numpy.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
py=/usr/bin/python3

bin="${CINEPILOT_BIN:-}"
args=()
dnn_scenario=""
dnn_out=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --bin) bin="$2"; shift 2 ;;
    --bin=*) bin="${1#--bin=}"; shift ;;
    --dnn)
      dnn_scenario="$root/config/scenarios/default.yaml"
      if [[ $# -gt 1 && "$2" != --* ]]; then dnn_scenario="$2"; shift; fi
      shift ;;
    --out) args+=("$1" "$2"); dnn_out="$2"; shift 2 ;;
    -h|--help) sed -n '2,20p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exec "$py" "$root/tools/eval/eval.py" --bin /bin/true --help ;;
    *) args+=("$1"); shift ;;
  esac
done

if ! "$py" -c 'import numpy, matplotlib' 2>/dev/null; then
  echo "run_eval.sh: $py needs numpy and matplotlib (apt-get install python3-numpy python3-matplotlib)" >&2
  exit 77  # "skipped" for ctest
fi

if [[ -z "$bin" ]]; then
  # Like tools/run_demo.sh: configure and build the executable in $CINEPILOT_BUILD_DIR (build/).
  build="${CINEPILOT_BUILD_DIR:-$root/build}"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCINEPILOT_BUILD_BENCHMARKS=OFF \
    -DCINEPILOT_BUILD_APP=ON >/dev/null
  cmake --build "$build" -j "${CINEPILOT_JOBS:-2}" --target cinepilot >&2
  bin="$build/src/app/cinepilot"
fi
if [[ ! -x "$bin" ]]; then
  echo "run_eval.sh: not an executable: $bin" >&2
  exit 2
fi

cd "$root"
if [[ -n "$dnn_scenario" ]]; then
  # The real-detector configuration alone (see the header).
  [[ -f models/nanodet_m416_coco.onnx ]] || { echo "run_eval.sh --dnn: models/nanodet_m416_coco.onnx missing (bash tools/models/fetch_models.sh)" >&2; exit 77; }
  [[ -f models/sim_assets/actors.txt ]] || echo "run_eval.sh --dnn: WARNING: models/sim_assets missing, the simulator draws its procedural actor (bash tools/setup.sh)" >&2
  out="${dnn_out:-$(mktemp -d /tmp/cinepilot-eval-dnn.XXXXXX)}"
  mkdir -p "$out"
  echo "run_eval.sh --dnn: $bin --scenario $dnn_scenario --detector dnn --out $out --quiet (load: $(cut -d' ' -f1-3 /proc/loadavg))" >&2
  /usr/bin/time -f "%U %S" -o "$out/cpu_s.txt" "$bin" --scenario "$dnn_scenario" --detector dnn --out "$out" --quiet
  exec "$py" - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
r = json.load(open(os.path.join(out, "report.json")))
user, system = (float(x) for x in open(os.path.join(out, "cpu_s.txt")).read().split()[:2])
t = r["tracking"]["truth"]
print("scenario %s, %.0f s simulated, detector %s" % (r["scenario"], r["duration_s"], r["mode"]["detector"]))
print("  tracked (truth IoU >= %.1f)   %.1f %%   (bar >= 90 %%)" % (t["iou_threshold"], 100 * t["tracked_fraction"]))
print("  actor RMSE                    %.2f m  (bar <= 1.0 m)" % r["actor_position_rmse_m"])
print("  collisions                    %d      (bar 0)" % r["collisions"])
print("  real-time factor              %.2fx  (bar >= 2x; wall clock, depends on the load)" % r["realtime_factor"])
print("  process CPU / simulated s     %.2f s  (user %.1f + sys %.1f s)" % ((user + system) / r["duration_s"], user, system))
print("  detector calls                %d, median %.1f ms wall" % (r["modules"]["detection"]["count"], r["modules"]["detection"]["median"]))
print("  losses %d, longest %.2f s, mean distance to the ideal viewpoint %.2f m" % (t["losses"], t["longest_loss_s"], r["mean_distance_to_ideal_viewpoint_m"]))
print("  report: %s" % os.path.join(out, "report.json"))
PY
fi
exec "$py" "$root/tools/eval/eval.py" --bin "$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")" ${args[@]+"${args[@]}"}
