#!/usr/bin/env bash
# Fuzzes every loader with libFuzzer + ASan + UBSan (tests/fuzz/fuzz_<name>.cpp): configures and
# builds the targets in their own build directory with Clang, then runs each target in turn for
# N inputs, starting from the regression corpus tests/fuzz/corpus/<name>/ (new interesting inputs
# are kept in the build directory's corpus, not in the repo). Any crash, sanitizer report,
# unexpected exception, timeout or leak stops that target, leaves its reproducer in
# $CPO_FUZZ_BUILD_DIR/artifacts/ and makes the script exit 1; add the reproducer to
# tests/fuzz/corpus/<name>/ once fixed, so the normal ctest replays it.
#
#   scripts/fuzz.sh [--quick] [--runs N] [--only NAME]
#     --quick   10,000 inputs per target (a smoke test of the build and the targets)
#     --runs N  inputs per target (default 10,000,000, the project's goal)
#     --only NAME  fuzz only fuzz_NAME (config, scm_spec, csv, archive, eval_document, ...)
# Env: CPO_FUZZ_BUILD_DIR (default build-fuzz), CXX (default clang++-14), FUZZ_FLAGS (extra
#      libFuzzer flags, e.g. "-jobs=2 -workers=2" or "-max_total_time=600").
# Needs clang-14 and libclang-rt-14-dev (libFuzzer and the sanitizer runtimes); the normal
# build does not.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${CPO_FUZZ_BUILD_DIR:-$root/build-fuzz}"
runs=10000000
only=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --quick) runs=10000 ;;
    --runs) runs="$2"; shift ;;
    --only) only="$2"; shift ;;
    -h|--help) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "fuzz: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ "$runs" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz: --runs expects an integer >= 1, got '$runs'" >&2; exit 2; }
cxx="${CXX:-clang++-14}"
command -v "$cxx" >/dev/null || { echo "fuzz: $cxx is missing (apt-get install clang-14 libclang-rt-14-dev)" >&2; exit 2; }

cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER="$cxx" \
  -DCPO_BUILD_FUZZERS=ON -DCPO_BUILD_TESTS=OFF >&2
targets=()
for src in "$root"/tests/fuzz/fuzz_*.cpp; do
  name="$(basename "$src" .cpp)"
  [[ -z "$only" || "$name" == "fuzz_$only" ]] && targets+=("$name")
done
[[ ${#targets[@]} -gt 0 ]] || { echo "fuzz: no target named fuzz_$only" >&2; exit 2; }
cmake --build "$build" -j "$(nproc)" --target "${targets[@]}" >&2

mkdir -p "$build/artifacts" "$build/logs"
failed=0
summary=()
for name in "${targets[@]}"; do
  short="${name#fuzz_}"
  corpus="$build/corpus/$short"
  mkdir -p "$corpus"
  log="$build/logs/$short.log"
  echo "fuzz: $name, $runs inputs (log $log)" >&2
  started=$(date +%s)
  # -timeout: an input that takes over 10 s is a hang; -rss_limit_mb: one that needs 2 GB, a leak
  # or an unbounded allocation. ASan's leak check runs at exit.
  # shellcheck disable=SC2086
  if ASAN_OPTIONS="detect_leaks=1:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
    "$build/fuzz/$name" -runs="$runs" -timeout=10 -rss_limit_mb=2048 -max_len=16384 -print_final_stats=1 \
      -dict="$root/tests/fuzz/cpo.dict" -artifact_prefix="$build/artifacts/$short-" ${FUZZ_FLAGS:-} \
      "$corpus" "$root/tests/fuzz/corpus/$short" >"$log" 2>&1; then
    status="ok"
  else
    status="FAILED (see $log and $build/artifacts/)"
    failed=1
  fi
  done_runs="$(grep -o 'Done [0-9]* runs' "$log" | tail -1 | grep -o '[0-9]*' || true)"
  summary+=("$short: ${done_runs:-?} inputs in $(( $(date +%s) - started )) s, $status")
done
printf 'fuzz: %s\n' "${summary[@]}" >&2
exit "$failed"
