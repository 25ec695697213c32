#!/usr/bin/env bash
# The benchmark record (issue 19): runs the speed benchmarks of tests/bench (Google Benchmark) and
# writes one JSON document of their figures, with the machine, the commit and the command of each,
# so that a CI pipeline can keep the series and compare a run with an earlier one.
#
#   scripts/bench.sh [--quick] [--json] [--out FILE] [--only NAME] [--compare BASELINE.json] [--margin X]
#     --quick     each benchmark's minimum time 0.05 s (those with a fixed iteration count keep it):
#                 a few minutes for the whole set, figures noisier
#     --json      print the document on stdout (the comparison, if any, goes to stderr)
#     --out FILE  where the document goes (default runs/bench/bench-<UTC time>.json)
#     --only NAME run only bench_NAME (repeatable)
#     --compare BASELINE.json  print, for every benchmark in both documents, the change of its CPU
#                 time per iteration and of its rate counters, flagging changes beyond the margin as
#                 "slower" / "faster"; informative: the exit status does not depend on it
#     --margin X  the noise margin of --compare as a fraction (default 0.25: on this 2-core machine
#                 under load, CPU times of the same commit vary by up to ~20% between runs)
# The set: env steps per tier (driving_step, navigation_step, manipulation_step), PPO's training
# loop (driving_ppo_loop), CPO's overhead (cpo_overhead), decision and explanation latency
# (decision_latency, explainer_latency), the nn engine (nn_mlp) and the SCM engine (scm_bench,
# scm_scale). The policy-evaluation benches (driving_policies, navigation_policies) measure
# success rates, not speed, and are not part of it.
# Env: CPO_BUILD_DIR (default build). Needs jq. Exit status: 0 when every benchmark ran, 1 when one
# failed, 2 on bad usage.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${CPO_BUILD_DIR:-$root/build}/bin"
all=(driving_step navigation_step manipulation_step driving_ppo_loop cpo_overhead decision_latency
     explainer_latency nn_mlp scm_bench scm_scale)

quick=0 json=0 out="" baseline="" margin=0.25 only=()
usage() { echo "usage: $0 [--quick] [--json] [--out FILE] [--only NAME] [--compare BASELINE.json] [--margin X]" >&2; exit 2; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --quick) quick=1 ;;
    --json) json=1 ;;
    --out) [[ $# -ge 2 ]] || usage; out="$2"; shift ;;
    --only) [[ $# -ge 2 ]] || usage; only+=("$2"); shift ;;
    --compare) [[ $# -ge 2 ]] || usage; baseline="$2"; shift ;;
    --margin) [[ $# -ge 2 ]] || usage; margin="$2"; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) usage ;;
  esac
  shift
done
command -v jq >/dev/null || { echo "bench: jq is needed (scripts/setup.sh installs it)" >&2; exit 2; }
[[ "$margin" =~ ^(0|[1-9][0-9]*)?(\.[0-9]+)?$ && "$margin" != "" && "$margin" != "." ]] \
  || { echo "bench: --margin expects a non-negative fraction (e.g. 0.25), got '$margin'" >&2; exit 2; }
if [[ -n "$baseline" ]]; then
  [[ -f "$baseline" ]] || { echo "bench: --compare $baseline: no such file" >&2; exit 2; }
  jq -e '.schema == "cpo-bench/1" and (.benchmarks | type == "array")' "$baseline" >/dev/null 2>&1 \
    || { echo "bench: --compare $baseline: expected a document written by scripts/bench.sh (schema cpo-bench/1)" >&2; exit 2; }
fi
selected=("${all[@]}")
if [[ ${#only[@]} -gt 0 ]]; then
  selected=()
  for name in "${only[@]}"; do
    [[ " ${all[*]} " == *" $name "* ]] || { echo "bench: --only $name: not one of ${all[*]}" >&2; exit 2; }
    selected+=("$name")
  done
fi
for name in "${selected[@]}"; do
  [[ -x "$bin/bench_$name" ]] || { echo "bench: $bin/bench_$name is missing; build first (scripts/build.sh)" >&2; exit 2; }
done
out="${out:-$root/runs/bench/bench-$(date -u +%Y%m%d-%H%M%S).json}"
mkdir -p "$(dirname "$out")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

flags=()
[[ $quick -eq 1 ]] && flags+=(--benchmark_min_time=0.05)
failed=0
for name in "${selected[@]}"; do
  command=("$bin/bench_$name" "${flags[@]}" --benchmark_format=json)
  echo "bench: ${command[*]}" >&2
  start=$SECONDS
  if "${command[@]}" >"$work/$name.json" 2>"$work/$name.err"; then
    # One record per benchmark: the standard fields and every user counter (the rest).
    jq --arg binary "bench_$name" --arg command "${command[*]#"$root/"}" --argjson seconds $((SECONDS - start)) '
      .benchmarks[] | select(.run_type != "aggregate") |
      {binary: $binary, name, command: $command, wall_seconds_of_binary: $seconds,
       iterations, real_time, cpu_time, time_unit,
       counters: (to_entries | map(select(.key as $k | ["name", "family_index", "per_family_instance_index",
         "run_name", "run_type", "repetitions", "repetition_index", "threads", "iterations", "real_time",
         "cpu_time", "time_unit", "label", "error_occurred", "error_message"] | index($k) | not)
         | select(.value | type == "number")) | from_entries)}' "$work/$name.json" >"$work/$name.records" \
      || { echo "bench: bench_$name printed no benchmark JSON" >&2; failed=1; }
  else
    echo "bench: bench_$name failed:" >&2
    tail -5 "$work/$name.err" >&2
    failed=1
  fi
done

commit="$(git -C "$root" rev-parse HEAD 2>/dev/null || echo unknown)"
dirty=false
[[ -n "$(git -C "$root" status --porcelain --untracked-files=no 2>/dev/null)" ]] && dirty=true
cpu="$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1)"
cat "$work"/*.records 2>/dev/null | jq -s \
  --arg commit "$commit" --argjson dirty "$dirty" --arg date "$(date -u +%Y-%m-%dT%H:%M:%SZ)" \
  --arg host "$(hostname)" --arg cpu "${cpu:-unknown}" --argjson cores "$(nproc)" \
  --arg load "$(cut -d' ' -f1-3 /proc/loadavg)" --arg kernel "$(uname -r)" \
  --arg mode "$([[ $quick -eq 1 ]] && echo quick || echo full)" --arg invocation "scripts/bench.sh $*" '
  {schema: "cpo-bench/1", commit: $commit, dirty: $dirty, date: $date, mode: $mode,
   machine: {host: $host, cpu: $cpu, cores: $cores, load_average_at_end: $load, kernel: $kernel},
   benchmarks: .}' >"$out.tmp"
mv "$out.tmp" "$out"
echo "bench: $(jq '.benchmarks | length' "$out") figures in $out" >&2

if [[ -n "$baseline" ]]; then
  # CPU time per iteration (robust to preemption on a loaded machine) and every counter whose name
  # says it is a rate or a latency; ratio new / old.
  jq -r --slurpfile old "$baseline" --argjson margin "$margin" '
    def key: "\(.binary) \(.name)";
    def fmt: if (. | fabs) >= 100 then round else . * 1000 | round / 1000 end;
    ($old[0].benchmarks | map({key: key, value: .}) | from_entries) as $base
    | "| benchmark | figure | baseline | this run | change | |", "|---|---|---|---|---|---|",
      (.benchmarks[] | . as $b | $base[key] as $a | select($a != null)
       | ([["cpu_time (\(.time_unit))", $a.cpu_time, .cpu_time, "time"]]
          + [.counters | to_entries[] | select($a.counters[.key] != null)
             | select(.key | test("per_s|_ms$|_us$|_ns$|p50|p99|latency|ratio"))
             | [.key, $a.counters[.key], .value, (if (.key | test("per_s")) then "rate" else "time" end)]])[]
       | . as [$figure, $was, $now, $kind]
       | (if $was == 0 then null else $now / $was end) as $r
       | (if $r == null then "" elif $kind == "rate" then (if $r < 1 / (1 + $margin) then "slower" elif $r > 1 + $margin then "faster" else "" end)
          else (if $r > 1 + $margin then "slower" elif $r < 1 / (1 + $margin) then "faster" else "" end) end) as $flag
       | "| \($b.binary) \($b.name) | \($figure) | \($was | fmt) | \($now | fmt) | \(if $r == null then "n/a" else "x\($r * 1000 | round / 1000)" end) | \($flag) |")' \
    "$out" >&2
  echo "bench: compared with $baseline (commit $(jq -r .commit "$baseline")); margin $margin; informative only" >&2
fi
[[ $json -eq 1 ]] && cat "$out"
exit $failed
