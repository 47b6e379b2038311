#!/usr/bin/env bash
# Soak benchmark: flies `cinepilot --realtime` for N minutes on the default scenario (its actor
# loops its path, `actor.at_end: loop`, so a flight longer than the scenario's 90 s keeps
# filming) and samples the process's resident memory (VmRSS from /proc/PID/status) and CPU
# time every few seconds. Reports the memory growth after warm-up: the median RSS of the last
# minute against the median RSS of the minute after warm-up (medians, so one sample taken
# while a report picture or a map snapshot is being built does not decide it), plus the
# least-squares slope over everything after warm-up.
#
# Usage: tools/bench/soak.sh [--minutes N] [--out DIR] [options] [-- cinepilot args...]
#   --minutes N         flight length in minutes (default 30; a decimal is fine)
#   --out DIR           output folder (default build-soak/soak-<date>): rss.csv, soak.json,
#                       run/ (the flight's report.json), cinepilot.log, rss.png with --plot
#   --warmup-minutes W  warm-up excluded from the growth (default 2; at most N/2)
#   --interval S        sampling period in seconds (default 5)
#   --max-growth-pct P  the bar (default 5): exit 3 when the growth exceeds it
#   --exe PATH          the executable (default build-soak/src/app/cinepilot; build it with
#                       cmake -S . -B build-soak -G Ninja -DCMAKE_BUILD_TYPE=Release &&
#                       cmake --build build-soak --target cinepilot)
#   --plot              also draw rss.png (Debian's /usr/bin/python3 with matplotlib)
# Exit status: 0 = flight ended normally and growth within the bar, 1 = the flight failed
# (non-zero exit or no report), 2 = bad arguments, 3 = growth above the bar.
# Timing is not judged here; run it under `nice -n 10` on a shared machine and note `uptime`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
minutes=30
out=""
warmup_min=2
interval_s=5
max_growth_pct=5
exe="$root/build-soak/src/app/cinepilot"
plot=0
extra=()
usage() { sed -n '2,25p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes="${2:?--minutes needs a value}"; shift ;;
    --out) out="${2:?--out needs a value}"; shift ;;
    --warmup-minutes) warmup_min="${2:?}"; shift ;;
    --interval) interval_s="${2:?}"; shift ;;
    --max-growth-pct) max_growth_pct="${2:?}"; shift ;;
    --exe) exe="${2:?}"; shift ;;
    --plot) plot=1 ;;
    -h|--help) usage; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) echo "soak.sh: unknown argument '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
is_number() { [[ "$1" =~ ^[0-9]+([.][0-9]+)?$ ]]; }
for pair in "minutes:$minutes" "warmup-minutes:$warmup_min" "interval:$interval_s" \
            "max-growth-pct:$max_growth_pct"; do
  if ! is_number "${pair#*:}"; then
    echo "soak.sh: --${pair%%:*} needs a non-negative number, got '${pair#*:}'" >&2; exit 2
  fi
done
if awk -v m="$minutes" -v i="$interval_s" 'BEGIN { exit !(m < 0.5 || i < 1) }'; then
  echo "soak.sh: --minutes must be >= 0.5 and --interval >= 1" >&2; exit 2
fi
if [ ! -x "$exe" ]; then
  echo "soak.sh: no executable at $exe (see --help for the build command, or pass --exe)" >&2
  exit 2
fi
# The warm-up must leave at least half the flight to judge.
warmup_min="$(awk -v w="$warmup_min" -v m="$minutes" 'BEGIN { print (w > m / 2 ? m / 2 : w) }')"
duration_s="$(awk -v m="$minutes" 'BEGIN { printf "%.0f", m * 60 }')"
[ -n "$out" ] || out="$root/build-soak/soak-$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$out"
csv="$out/rss.csv"
log="$out/cinepilot.log"

echo "[soak] cinepilot --realtime --duration $duration_s on the default scenario -> $out"
echo "[soak] load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
start_load="$(cut -d' ' -f1-3 /proc/loadavg)"
(cd "$root" && exec "$exe" --realtime --duration "$duration_s" --quiet --out "$out/run" \
  "${extra[@]}") >"$log" 2>&1 &
pid=$!
clk_tck="$(getconf CLK_TCK)"
echo "t_s,rss_kb,cpu_s,threads" > "$csv"
t0="$(date +%s.%N)"
# Sample until the process is gone. utime + stime are fields 14 and 15 of /proc/PID/stat
# (after the parenthesised name, which may hold spaces: cut after the last ')').
while kill -0 "$pid" 2>/dev/null; do
  status="$(cat "/proc/$pid/status" 2>/dev/null || true)"
  stat="$(cat "/proc/$pid/stat" 2>/dev/null || true)"
  [ -n "$status" ] && [ -n "$stat" ] || break
  rss_kb="$(awk '/^VmRSS:/ { print $2 }' <<<"$status")"
  threads="$(awk '/^Threads:/ { print $2 }' <<<"$status")"
  cpu_s="$(awk -v tck="$clk_tck" '{ sub(/^.*\) /, ""); printf "%.2f", ($12 + $13) / tck }' <<<"$stat")"
  now="$(date +%s.%N)"
  [ -n "$rss_kb" ] && printf '%.1f,%s,%s,%s\n' "$(awk -v a="$now" -v b="$t0" 'BEGIN { print a - b }')" \
    "$rss_kb" "$cpu_s" "$threads" >> "$csv"
  sleep "$interval_s"
done
rc=0
wait "$pid" || rc=$?
end_load="$(cut -d' ' -f1-3 /proc/loadavg)"

# Growth: median of the last minute vs median of [warm-up, warm-up + 1 min).
summary="$(awk -F, -v w="$warmup_min" -v bar="$max_growth_pct" '
  function median(a, n,   i, j, t) {
    for (i = 2; i <= n; ++i) { t = a[i]; for (j = i - 1; j >= 1 && a[j] > t; --j) a[j + 1] = a[j]; a[j + 1] = t }
    return n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2
  }
  NR > 1 { n++; t[n] = $1; r[n] = $2; c[n] = $3; if ($2 > peak) peak = $2 }
  END {
    if (n < 3) { print "{\"error\": \"fewer than 3 samples\"}"; exit }
    last = t[n]; ws = w * 60
    nw = 0; ne = 0; nf = 0; sx = sy = sxx = sxy = 0; peak_after = 0
    for (i = 1; i <= n; ++i) {
      if (t[i] >= ws && t[i] < ws + 60) warm[++nw] = r[i]
      if (t[i] >= last - 60) endv[++ne] = r[i]
      if (t[i] >= ws) { nf++; sx += t[i]; sy += r[i]; sxx += t[i] * t[i]; sxy += t[i] * r[i]; if (r[i] > peak_after) peak_after = r[i] }
    }
    if (nw == 0 || ne == 0) { print "{\"error\": \"no samples in the warm-up or last minute\"}"; exit }
    mw = median(warm, nw); me = median(endv, ne)
    slope = (nf > 1 && nf * sxx - sx * sx > 0) ? (nf * sxy - sx * sy) / (nf * sxx - sx * sx) : 0
    growth = 100 * (me - mw) / mw
    printf "{\"samples\": %d, \"sampled_s\": %.1f, \"warmup_s\": %.0f, ", n, last, ws
    printf "\"rss_first_kb\": %d, \"rss_warm_median_kb\": %.0f, \"rss_end_median_kb\": %.0f, ", r[1], mw, me
    printf "\"rss_peak_kb\": %d, \"rss_peak_after_warmup_kb\": %d, ", peak, peak_after
    printf "\"growth_pct\": %.2f, \"slope_kb_per_min\": %.1f, ", growth, slope * 60
    printf "\"cpu_s\": %.1f, \"bar_pct\": %s, \"within_bar\": %s}", c[n], bar, (growth <= bar ? "true" : "false")
  }' "$csv")"

report="$out/run/report.json"
flight_status="missing"
if [ -f "$report" ]; then
  flight_status="$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("status","?"))' "$report" 2>/dev/null || echo unreadable)"
fi
cat > "$out/soak.json" <<EOF
{
  "command": "cinepilot --realtime --duration $duration_s --quiet ${extra[*]}",
  "minutes": $minutes,
  "interval_s": $interval_s,
  "exit_code": $rc,
  "report_status": "$flight_status",
  "load_average_start": "$start_load",
  "load_average_end": "$end_load",
  "rss": $summary
}
EOF
echo "[soak] $(cat "$out/soak.json" | tr -s ' \n' ' ')"

if [ "$plot" -eq 1 ]; then
  /usr/bin/python3 - "$csv" "$out/rss.png" "$warmup_min" <<'PY' || echo "[soak] plot failed (matplotlib?)"
import csv, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
rows = list(csv.DictReader(open(sys.argv[1])))
t = [float(r["t_s"]) / 60 for r in rows]
rss = [int(r["rss_kb"]) / 1024 for r in rows]
fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(t, rss, lw=1)
ax.axvline(float(sys.argv[3]), color="grey", ls="--", lw=0.8, label="end of warm-up")
ax.set_xlabel("time since start [min]")
ax.set_ylabel("VmRSS [MiB]")
ax.set_ylim(bottom=0)
ax.grid(alpha=0.3)
ax.legend(loc="lower right")
ax.set_title("cinepilot --realtime soak: resident memory")
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=110)
PY
fi

if [ "$rc" -ne 0 ] || [ "$flight_status" = "missing" ]; then
  echo "[soak] flight failed (exit $rc, report $flight_status); see $log" >&2; exit 1
fi
if grep -q '"within_bar": false' <<<"$summary"; then
  echo "[soak] memory grew more than ${max_growth_pct}% after warm-up" >&2; exit 3
fi
if grep -q '"error"' <<<"$summary"; then exit 1; fi
exit 0
