#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang (-fsanitize=fuzzer,address,undefined, in
# build-fuzz/) and runs each for N seconds on a scratch copy of its seed corpus. Prints one line
# per target and exits non-zero if any target found something (crash, sanitizer report,
# timeout, out-of-memory, leak) or failed to build.
#
# Usage: tools/fuzz.sh [--seconds N] [-j N] [--keep] [target...]
#   --seconds N   run time per target (default 60)
#   -j, --jobs N  build parallelism (default: nproc)
#   --keep        keep the scratch corpora (default: removed after a clean run)
#   target        fuzz_<name> or <name> (default: every target the build dir lists)
# Findings are saved under build-fuzz/findings/<target>/ (the crashing input and the log).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build-fuzz"
seconds=60
jobs="$(nproc)"
keep=0
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift ;;
    -j|--jobs) jobs="$2"; shift ;;
    --keep) keep=1 ;;
    -h|--help) sed -n '2,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
    *) t="$1"; [[ "$t" == fuzz_* ]] || t="fuzz_$t"; targets+=("$t") ;;
  esac
  shift
done
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
  echo "fuzz.sh: --seconds needs a positive integer" >&2; exit 2
fi

cc="${CINEPILOT_FUZZ_CC:-clang-14}"
cxx="${CINEPILOT_FUZZ_CXX:-clang++-14}"
if ! command -v "$cxx" >/dev/null 2>&1; then
  echo "fuzz.sh: $cxx not found (bash tools/setup.sh installs clang-14 and libclang-rt-14-dev)" >&2
  exit 2
fi

# ccache (when installed) makes a rebuild after a small edit cheap (CI starts from a clean
# build dir; the cache survives between runs on the same machine).
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
# -O1 -g without NDEBUG: assertions (ours and Eigen's) stay on as extra oracles.
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  "${launcher[@]}" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DCINEPILOT_SANITIZE=address -DCINEPILOT_BUILD_FUZZERS=ON -DCINEPILOT_BUILD_TESTS=OFF \
  -DCINEPILOT_BUILD_APP=OFF -DCINEPILOT_BUILD_BENCHMARKS=OFF >/dev/null

if [ "${#targets[@]}" -eq 0 ]; then
  while IFS= read -r t; do [ -n "$t" ] && targets+=("$t"); done < "$build/fuzz/fuzzers.txt"
fi
if [ "${#targets[@]}" -eq 0 ]; then
  echo "fuzz.sh: no fuzz targets configured" >&2; exit 1
fi
for t in "${targets[@]}"; do
  if ! grep -qx "$t" "$build/fuzz/fuzzers.txt"; then
    echo "fuzz.sh: unknown target '$t' (have: $(tr '\n' ' ' < "$build/fuzz/fuzzers.txt"))" >&2
    exit 2
  fi
done

echo "[fuzz] building ${targets[*]} (-j $jobs)"
cmake --build "$build" -j "$jobs" --target "${targets[@]}"

# UBSan findings are fatal; leaks count (a loader that leaks on bad input is a finding).
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=1:symbolize=1:allocator_may_return_null=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"

scratch="$(mktemp -d "${TMPDIR:-/tmp}/cinepilot-fuzz.XXXXXX")"
status=0
lines=()
for t in "${targets[@]}"; do
  # A target may raise the input size limit (`// fuzz-max-len: N` in its source).
  max_len=16384
  [ -f "$build/fuzz/$t.max_len" ] && max_len="$(cat "$build/fuzz/$t.max_len")"
  corpus="$scratch/$t/corpus"
  findings="$build/findings/$t"
  mkdir -p "$corpus" "$findings"
  n=0
  # A line is a seed file or a directory of generated seeds (fuzz/<name>_seeds.cpp output).
  while IFS= read -r entry; do
    if [ -d "$entry" ]; then
      files=("$entry"/*)
    else
      files=("$entry")
    fi
    for seed in "${files[@]}"; do
      [ -f "$seed" ] || continue
      n=$((n + 1))
      # Cropped to the fuzzer's max_len (a long recording's first packets are seed enough).
      head -c "$max_len" "$seed" > "$corpus/seed-$n-$(basename "$seed")"
    done
  done < "$build/fuzz/$t.seeds"
  # Dictionary: the keys the seeds use (YAML targets profit; harmless for binary ones).
  dict="$scratch/$t/keys.dict"
  if [ "$n" -gt 0 ]; then
    cat "$corpus"/* 2>/dev/null | grep -aoE '^[[:space:]-]*[A-Za-z_][A-Za-z0-9_]*:' |
      sed -E 's/^[[:space:]-]*//' | sort -u | head -500 |
      sed -E 's/(.*)/"\1"/' > "$dict" || true
  fi
  dict_arg=()
  [ -s "$dict" ] && dict_arg=(-dict="$dict")
  log="$findings/last-run.log"
  rc=0
  (cd "$findings" && "$build/fuzz/$t" "$corpus" -max_total_time="$seconds" -max_len="$max_len" \
    -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 "${dict_arg[@]}" \
    -artifact_prefix="$findings/" >"$log" 2>&1) || rc=$?
  runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  cov="$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | cut -d' ' -f2)"
  size="$(ls "$corpus" | wc -l)"
  if [ "$rc" -eq 0 ]; then
    lines+=("$(printf '%-24s ok       %4ss  %9s runs  cov %-5s corpus %s (from %s seeds)' \
      "$t" "$seconds" "${runs:-?}" "${cov:-?}" "$size" "$n")")
  else
    status=1
    kind="$(grep -m1 -oE 'ERROR: (AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|libFuzzer): [a-zA-Z-]+|runtime error: .*|cinepilot fuzz invariant broken: .*|uncaught exception|deadly signal|timeout|out-of-memory' "$log" || true)"
    art="$(grep -m1 -oE "Test unit written to [^ ]+" "$log" | sed 's/Test unit written to //' || true)"
    lines+=("$(printf '%-24s FINDING  %s; input %s; log %s' "$t" "${kind:-rc=$rc}" "${art:-?}" "$log")")
  fi
done

echo "[fuzz] results (${seconds}s per target):"
for l in "${lines[@]}"; do echo "  $l"; done
if [ "$status" -eq 0 ] && [ "$keep" -eq 0 ]; then rm -rf "$scratch"; else echo "[fuzz] corpora kept in $scratch"; fi
exit "$status"
