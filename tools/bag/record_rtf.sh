#!/bin/bash
# What recording costs a run (a measurement, not a test): alternates N times a lock-step run
# without and with --record and prints each run's real-time factor (report.json), the
# recorder's dropped count, the process time, the load average and the bag's size.
#   tools/bag/record_rtf.sh CINEPILOT N DURATION_S [flags for the recorded runs, e.g. --record-images jpeg]
# Runs under nice -n 10 (the machine is shared); bags go to $OUT (default /tmp/record_rtf) and
# are deleted after each run.
set -u
exe=$1; n=$2; dur=$3; shift 3
out=${OUT:-/tmp/record_rtf}; mkdir -p "$out"
for i in $(seq 1 "$n"); do
  for mode in none rec; do
    la=$(cut -d' ' -f1 /proc/loadavg)
    if [ $mode = none ]; then flags=(); else flags=(--record "$out/r.bag" "$@"); fi
    s=$(date +%s.%N)
    nice -n 10 "$exe" --duration "$dur" --quiet --no-pictures --out "$out/$mode" "${flags[@]}" \
      > "$out/$mode.log" 2>&1 || { echo "FAIL ($mode)"; tail "$out/$mode.log"; }
    e=$(date +%s.%N)
    rtf=$(/usr/bin/python3 -c "import json;r=json.load(open('$out/$mode/report.json'));print('%.3f dropped=%s'%(r['realtime_factor'], r.get('recording',{}).get('dropped_messages','-')))")
    size=$([ $mode = rec ] && du -m "$out/r.bag" | cut -f1 || echo -)
    echo "$i $mode rtf=$rtf process_s=$(echo "$e - $s" | bc) load=$la bag_mb=$size"
    [ $mode = rec ] && grep -h "recording " "$out/rec.log" | sed 's/^.*\] //'
    rm -f "$out/r.bag"
  done
done
