#!/usr/bin/env bash
# Builds cinepilot under a sanitizer and runs the ctest suite (and, when the executable is built,
# a 20 s lock-step and a 10 s --realtime flight) under it. Each sanitizer has its own build
# directory: build-asan/ (AddressSanitizer + UndefinedBehaviorSanitizer) and build-tsan/
# (ThreadSanitizer). Exits non-zero on any failing test or sanitizer report.
#
# Usage: tools/check_sanitizers.sh [address|thread|both] [options]
#   -L, --label LABEL  only the tests with this ctest label (repeatable: core, mapping, ...);
#                      builds only those tests' targets and skips the flights unless --app
#   --app              also build the cinepilot executable and fly it (default without -L)
#   --no-app           never fly
#   -j, --jobs N       build and test parallelism (default: nproc)
#   --ctest ARGS       extra arguments for ctest, one string (e.g. "-R Distance")
#   --timeout-scale N  multiply every test's ctest TIMEOUT by N (integer, default 1): the
#                      simulator runs several times slower instrumented, TSan most. ctest's own
#                      --timeout does not do this (it only applies to tests without a TIMEOUT)
# A full run of both on 2 cores takes a long time (every module under two instrumented builds).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
supp_dir="$root/tools/sanitizers"

which_san="address"
labels=()
app="auto"
jobs="$(nproc)"
ctest_extra=""
timeout_scale=1
while [ $# -gt 0 ]; do
  case "$1" in
    address|asan) which_san="address" ;;
    thread|tsan) which_san="thread" ;;
    both) which_san="both" ;;
    -L|--label) labels+=("$2"); shift ;;
    --app) app="yes" ;;
    --no-app) app="no" ;;
    -j|--jobs) jobs="$2"; shift ;;
    -j[0-9]*) jobs="${1#-j}" ;;
    --ctest) ctest_extra="$2"; shift ;;
    --timeout-scale) timeout_scale="$2"; shift ;;
    -h|--help) sed -n '2,18p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "check_sanitizers.sh: unknown argument '$1' (try --help)" >&2; exit 2 ;;
  esac
  shift
done
if ! [[ "$timeout_scale" =~ ^[1-9][0-9]*$ ]]; then
  echo "check_sanitizers.sh: --timeout-scale '$timeout_scale': use an integer >= 1" >&2; exit 2
fi
if [ "$app" = "auto" ]; then
  if [ "${#labels[@]}" -gt 0 ]; then app="no"; else app="yes"; fi
fi

# Runtime options. halt_on_error makes UBSan findings fatal (the build keeps -fsanitize-recover
# so a report prints its full stack first); detect_leaks stays on for ASan.
asan_options="detect_leaks=1:abort_on_error=0:halt_on_error=1:strict_string_checks=1"
asan_options+=":detect_stack_use_after_return=1:check_initialization_order=1"
asan_options+=":suppressions=$supp_dir/asan.supp"
lsan_options="suppressions=$supp_dir/lsan.supp:print_suppressions=0"
ubsan_options="halt_on_error=1:print_stacktrace=1:suppressions=$supp_dir/ubsan.supp"
tsan_options="halt_on_error=0:second_deadlock_stack=1:history_size=4"
tsan_options+=":suppressions=$supp_dir/tsan.supp"

status=0
summary=()

run_one() {
  local san="$1" build
  case "$san" in
    address) build="$root/build-asan" ;;
    thread) build="$root/build-tsan" ;;
  esac
  local log_dir="$build/sanitizer-logs"
  echo "=== [$san] configure $build"
  # ccache (when installed) makes a re-run after a small edit cheap; the instrumented objects
  # never collide with the Release ones (the flags are part of ccache's key).
  local launcher=()
  if command -v ccache >/dev/null 2>&1; then
    launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
  fi
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCINEPILOT_SANITIZE="$san" -DCINEPILOT_BUILD_TESTS=ON -DCINEPILOT_BUILD_BENCHMARKS=OFF \
    -DCINEPILOT_BUILD_APP=ON -DCINEPILOT_TEST_TIMEOUT_SCALE="$timeout_scale" \
    "${launcher[@]}" >/dev/null

  local targets=()
  if [ "${#labels[@]}" -gt 0 ]; then
    # Test targets are named <module>_<name>_test (cinepilot_add_test) and labelled <module>.
    # Tests added with add_test (scripts) carry their programs as build-tree paths in the
    # command line (cinepilot, vlp16_send, ...): those targets are built too, or the label's
    # script tests would fail for a missing executable rather than for a finding.
    local l t all_targets
    all_targets="$(ninja -C "$build" -t targets all | sed -n 's/^\([A-Za-z0-9_]*\): .*/\1/p')"
    for l in "${labels[@]}"; do
      while IFS= read -r t; do targets+=("$t"); done < <(
        sed -n "s/^\(${l}_[A-Za-z0-9_]*_test\)$/\1/p" <<<"$all_targets" | sort -u)
      while IFS= read -r t; do
        if grep -qx "$t" <<<"$all_targets"; then targets+=("$t"); fi
      done < <(ctest --test-dir "$build" -N -V -L "$l" 2>/dev/null | grep 'Test command:' |
        grep -o "$build/[^\" ]*" | xargs -r -n1 basename | sort -u)
    done
    if [ "$app" = "yes" ]; then targets+=(cinepilot); fi
    if [ "${#targets[@]}" -gt 0 ]; then
      mapfile -t targets < <(printf '%s\n' "${targets[@]}" | sort -u)
    fi
    if [ "${#targets[@]}" -eq 0 ]; then
      echo "=== [$san] no test targets for labels: ${labels[*]}" >&2
      status=1; summary+=("$san: no targets"); return
    fi
  fi
  echo "=== [$san] build ${targets[*]:-everything} (-j $jobs)"
  if ! cmake --build "$build" -j "$jobs" ${targets[@]:+--target "${targets[@]}"}; then
    status=1; summary+=("$san: BUILD FAILED"); return
  fi
  # A header edited in the working tree during the build leaves objects compiled against the
  # old and the new layout linked together (crashes that are no sanitizer finding): build
  # again until ninja has nothing left to do.
  local pass out
  for pass in 1 2 3 4 5; do
    out="$(cmake --build "$build" -j "$jobs" ${targets[@]:+--target "${targets[@]}"} 2>&1)" || {
      echo "$out"; status=1; summary+=("$san: BUILD FAILED"); return; }
    if grep -q 'no work to do' <<<"$out"; then break; fi
    echo "=== [$san] sources changed during the build: rebuilt ($pass)"
    if [ "$pass" -eq 5 ]; then
      status=1; summary+=("$san: sources kept changing during the build"); return
    fi
  done
  echo "=== [$san] tree: $(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet HEAD -- src include tests || echo ' + uncommitted changes') at $(date -u +%H:%M) UTC"

  # Every process of this run writes its sanitizer reports under log_dir as well as to stderr,
  # so a report that a test swallowed (a death test, a child process) still fails the run.
  rm -rf "$log_dir"; mkdir -p "$log_dir"
  local env_vars=(
    "ASAN_OPTIONS=$asan_options:log_path=$log_dir/asan"
    "LSAN_OPTIONS=$lsan_options"
    "UBSAN_OPTIONS=$ubsan_options:log_path=$log_dir/ubsan"
    "TSAN_OPTIONS=$tsan_options:log_path=$log_dir/tsan"
  )
  local ctest_args=(--test-dir "$build" --output-on-failure -j "$jobs" --timeout 1500)
  # One -L with the labels as alternatives: ctest ANDs repeated -L options, so "-L a -L b"
  # selected only tests carrying both labels (none, for two modules).
  if [ "${#labels[@]}" -gt 0 ]; then
    ctest_args+=(-L "^($(IFS='|'; echo "${labels[*]}"))\$")
  fi
  # shellcheck disable=SC2206
  [ -n "$ctest_extra" ] && ctest_args+=($ctest_extra)

  echo "=== [$san] ctest ${ctest_args[*]:2}"
  local ctest_rc=0
  env "${env_vars[@]}" ctest "${ctest_args[@]}" | tee "$log_dir/ctest.txt" || ctest_rc=$?
  local tests_line
  tests_line="$(grep -E 'tests passed|tests failed' "$log_dir/ctest.txt" | tail -1 || true)"
  [ "$ctest_rc" -ne 0 ] && status=1

  local flights="not flown"
  if [ "$app" = "yes" ]; then
    local exe="$build/src/app/cinepilot"
    if [ -x "$exe" ]; then
      flights=""
      local mode args
      for mode in lockstep realtime; do
        if [ "$mode" = lockstep ]; then args=(--duration 20); else args=(--duration 10 --realtime); fi
        echo "=== [$san] cinepilot ${args[*]}"
        local rc=0
        (cd "$root" && env "${env_vars[@]}" "$exe" "${args[@]}" --quiet \
          --out "$build/sanitizer-run-$mode") || rc=$?
        flights+="$mode rc=$rc "
        [ "$rc" -ne 0 ] && status=1
      done
    else
      flights="cinepilot not built"
    fi
  fi

  local reports
  reports="$(find "$log_dir" -name '[atu]*san.*' -size +0 2>/dev/null | wc -l)"
  if [ "$reports" -gt 0 ]; then
    status=1
    echo "=== [$san] sanitizer reports in $log_dir:"
    find "$log_dir" -name '[atu]*san.*' -size +0 -print | head -20
    local f
    for f in $(find "$log_dir" -name '[atu]*san.*' -size +0 | head -3); do
      echo "--- $f"; head -40 "$f"
    done
  fi
  summary+=("$san: ctest rc=$ctest_rc (${tests_line:-no summary}); flights: $flights; report files: $reports")
}

case "$which_san" in
  both) run_one address; run_one thread ;;
  *) run_one "$which_san" ;;
esac

echo "=== summary"
for s in "${summary[@]}"; do echo "  $s"; done
exit "$status"
