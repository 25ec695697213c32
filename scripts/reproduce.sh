#!/usr/bin/env bash
# Reproduce the paper's tables and figures (issue 19), one command per target, with the paper's
# numbers beside ours (labelled as the paper's). Every target trains what it needs from scratch
# into one run cache under --out (OUT/<tier>/<method>-seed<S>, shared by all targets, so `all`
# never trains the same (config, seed) twice and a rerun resumes), evaluates, and tabulates with
# cpo-compare (mean ± sd over the seeds, 95% CI, Welch t + Cohen's d against PPO, and with >= 3
# methods a one-way ANOVA with Tukey HSD across them).
#
#   scripts/reproduce.sh TARGET [--quick] [--out DIR] [--jobs N] [--tiers "driving navigation"]
#   TARGET: table3 | table4 | table5 | figure2 | figure3 | figure4 | all | results
#     table3   the safety protocol: CPO's collision rate, CFS and decision latency per tier (the
#              paper's CARLA column = our driving tier, its TurtleBot3 column = our navigation
#              tier) against the thresholds <= 10 %, >= 0.75, <= 200 ms, each marked met/missed
#     table4   PPO, PPO+SHAP, PPO+LIME, DAC and CPO on every tier and aggregated over the tiers:
#              return, CFS, latency, collision rate, sigma of return across the tier's conditions;
#              a method a tier has no config for (DAC: configs/ENV_dac.json) is "not available"
#     table5, figure2   CPO under SCM misspecification: cpo-sensitivity on configs/driving_cpo.json
#     figure3  return against escalating perturbation strength, CPO vs PPO per tier (the table's
#              runs, evaluated again at each strength: nothing retrained), mean with a 95% CI band
#              over the evaluation episodes of all seeds. Strength axes (env options, cpo-eval
#              --env-option): driving rain_intensity in condition train (0 0.25 0.5 0.75 1),
#              navigation sector_dropout in condition sensor_dropout (0 0.125 0.25 0.5 0.75),
#              manipulation actuator_noise_sd in condition actuator_noise (0 0.1 0.2 0.3 0.5)
#     figure4  the lambda Pareto frontier on driving: CPO over a lambda grid (0 = PPO, the tuner's
#              lambda* = configs/driving_cpo.json's /cpo/lambda, marked), CFS against the mean
#              decision latency and CFS and return against lambda, in the train condition
#     all      every target above
#     results  only regenerate docs/results.md from the recorded full runs (docs/results/)
#   --quick    3 seeds x 16,384 steps, 10 evaluation episodes (1 for post-hoc explainers): a smoke
#              test of the pipeline; its numbers are labelled "quick" in every table
#   --out DIR  the run cache and the tables (default runs/reproduce, runs/reproduce-quick)
#   --jobs N   runs trained/evaluated at once (default 2)
#   --tiers    the tiers of table3/table4 (default: driving navigation manipulation, those whose
#              configs/ENV_ppo.json and configs/ENV_cpo.json exist)
# Writes OUT/table3.{md,csv,json}, OUT/table4.{md,csv,json}, OUT/table5.* and OUT/figure2.* (from
# cpo-sensitivity), OUT/figure3.{png,csv,json,md}, OUT/figure4.{png,csv,json,md}, and OUT/<tier>/
# (the run cache and the shift tables of each tier, scripts/shift.sh; figure3's and figure4's own
# cpo-compare tables in OUT/figure3/<tier>/ and OUT/figure4/).
# A full run (no --quick) whose settings are the defaults (no SHIFT_*/FIGURE*_ overrides) records
# each target it ran in docs/results/ (its tables, the figures' CSV and PNG, TARGET.run.json: wall
# time, machine, commit, command) and regenerates docs/results.md from every recorded target;
# a target never run in full is marked "not run in full yet" there (CPO_RESULTS_DIR: another
# directory than docs/).
# Env: CPO_BUILD_DIR, CPO_LAUNCHER (a prefix command for every cpo-train / cpo-eval process, see
# scripts/shift.sh and scripts/parallel_launcher.sh; cpo-sensitivity trains in its own process and
# does not go through it), SHIFT_* (scripts/shift.sh), FIGURE3_STRENGTHS (one strength list for
# every tier), FIGURE4_LAMBDAS (the grid; default "0 0.5 1 lambda* 2", 0 and lambda* always in),
# FIGURE4_TUNING (a cpo-train --tune-lambda OUT/tuning/result.json whose "lambda" is lambda*).
# Exit status: 0 when every run trained and evaluated (the paper's figures may be missed: they are
# reported, not enforced), 1 on a failed run, 2 on bad usage.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${CPO_BUILD_DIR:-$root/build}/bin"

usage() { echo "usage: $0 table3|table4|table5|figure2|figure3|figure4|all|results [--quick] [--out DIR] [--jobs N] [--tiers \"T ...\"]" >&2; exit 2; }
[[ $# -ge 1 ]] || usage
target="$1"
shift
given_args="$*"
case "$target" in
  -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
  table3 | table4 | table5 | figure2 | figure3 | figure4 | all | results) ;;
  *) usage ;;
esac
quick=0 out="" jobs=2 tiers=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --quick) quick=1 ;;
    --out) [[ $# -ge 2 ]] || usage; out="$2"; shift ;;
    --jobs) [[ $# -ge 2 ]] || usage; jobs="$2"; shift ;;
    --tiers) [[ $# -ge 2 ]] || usage; tiers="$2"; shift ;;
    *) usage ;;
  esac
  shift
done
[[ "$jobs" =~ ^[1-9][0-9]*$ ]] || { echo "reproduce: --jobs expects an integer >= 1, got '$jobs'" >&2; exit 2; }
command -v jq >/dev/null || { echo "reproduce: jq is needed (scripts/setup.sh installs it)" >&2; exit 2; }
results_dir="${CPO_RESULTS_DIR:-$root/docs}"
if [[ "$target" == results ]]; then
  # shellcheck source=scripts/results_md.sh
  source "$root/scripts/results_md.sh"
  write_results_md "$results_dir"
  exit 0
fi
for tool in cpo-train cpo-eval cpo-compare cpo-sensitivity; do
  [[ -x "$bin/$tool" ]] || { echo "reproduce: $bin/$tool is missing; build first (scripts/build.sh)" >&2; exit 2; }
done
if [[ -z "$tiers" ]]; then
  for tier in driving navigation manipulation; do
    [[ -f "$root/configs/${tier}_ppo.json" && -f "$root/configs/${tier}_cpo.json" ]] && tiers+="$tier "
  done
fi
for tier in $tiers; do
  case "$tier" in driving | navigation | manipulation) ;; *) echo "reproduce: --tiers: unknown tier '$tier'" >&2; exit 2 ;; esac
  [[ -f "$root/configs/${tier}_ppo.json" ]] || { echo "reproduce: --tiers: $tier has no configs/${tier}_ppo.json" >&2; exit 2; }
done
label=full
if [[ $quick -eq 1 ]]; then
  label=quick
  out="${out:-$root/runs/reproduce-quick}"
else
  out="${out:-$root/runs/reproduce}"
fi
mkdir -p "$out"
log() { echo "reproduce: $*" >&2; }
want() { [[ "$target" == all || " $* " == *" $target "* ]]; }

# shift_tier TIER METHODS [REPORT [CONDITIONS]]: the tier's runs in OUT/TIER (scripts/shift.sh
# resumes what exists, so the targets share the cache) and its cpo-compare table in REPORT
# (default OUT/TIER) over CONDITIONS (default SHIFT_CONDITIONS or the tier's).
shift_tier() {
  local tier="$1" methods="$2" report="${3:-$out/$1}" conditions="${4:-${SHIFT_CONDITIONS:-}}"
  local args=(--env "$tier" --json --out "$out/$tier")
  [[ $quick -eq 1 ]] && args+=(--quick)
  log "$tier: $methods${conditions:+ (conditions: $conditions)}"
  mkdir -p "$report"
  SHIFT_METHODS="$methods" SHIFT_JOBS="$jobs" SHIFT_REPORT_DIR="$report" SHIFT_CONDITIONS="$conditions" \
    CPO_BUILD_DIR="${CPO_BUILD_DIR:-$root/build}" \
    "$root/scripts/shift.sh" "${args[@]}" >/dev/null 2>"$report.log" \
    || { log "$tier failed (log: $report.log)"; tail -5 "$report.log" >&2; return 1; }
}

# A full run with the default settings is recorded in docs/results/ (see the header).
record=0
if [[ $quick -eq 0 ]]; then
  record=1
  for variable in SHIFT_SEEDS SHIFT_STEPS SHIFT_EPISODES SHIFT_POSTHOC_EPISODES SHIFT_CONDITIONS FIGURE3_STRENGTHS \
    FIGURE4_LAMBDAS FIGURE4_TUNING; do
    if [[ -n "${!variable:-}" ]]; then
      record=0
      log "$variable is set: this full run is not recorded in $results_dir/results.md (its settings are not the defaults)"
    fi
  done
fi
# shellcheck source=scripts/results_md.sh
source "$root/scripts/results_md.sh"
command_line="scripts/reproduce.sh $target $given_args"
# finished TARGET START FILES...: records TARGET's full run (wall time since START) in docs/results/.
finished() {
  local name="$1" start="$2"
  shift 2
  log "$name ($label) done in $((SECONDS - start)) s"
  [[ $record -eq 1 ]] || return 0
  # The runs a target read from the cache may have been trained by an earlier invocation (or
  # copied in): their own training time is recorded beside the wall time.
  local runs=() tier
  case "$name" in
    table3 | figure3) for tier in $tiers; do runs+=("$out/$tier"/{ppo,cpo}-seed*.train.json); done ;;
    table4) for tier in $tiers; do runs+=("$out/$tier"/*-seed*.train.json); done ;;
    figure4) runs+=("$out/driving"/{ppo,cpo,cpo_lambda*}-seed*.train.json) ;;
  esac
  local train_seconds=null
  local existing=()
  for run in "${runs[@]}"; do [[ -f "$run" ]] && existing+=("$run"); done
  [[ ${#existing[@]} -gt 0 ]] && train_seconds="$(jq -s '[.[] | .global_step / .sps] | add | round' "${existing[@]}")"
  record_result "$results_dir" "$name" $((SECONDS - start)) "$command_line" "$tiers" "$train_seconds" "${#existing[@]}" "$@"
}

# The methods a tier runs for the tables asked for: table4 needs the baselines too.
methods_of() {
  local tier="$1" methods="ppo cpo"
  if want table4; then
    methods="ppo cpo ppo_shap ppo_lime"
    [[ -f "$root/configs/${tier}_dac.json" ]] && methods+=" dac"
  fi
  echo "$methods"
}

t0=$SECONDS
if want table3 table4; then
  for tier in $tiers; do
    mkdir -p "$out/$tier"
    shift_tier "$tier" "$(methods_of "$tier")" || exit 1
  done
fi

if want table3; then
  # Table 3: CPO per tier against the thresholds. The paper's columns: CARLA -> driving,
  # TurtleBot3 -> navigation.
  for tier in $tiers; do jq --arg tier "$tier" '{($tier): .}' "$out/$tier/table.json"; done | jq -s add \
    | jq --arg mode "$label" '
      def paper: {driving: {collision_rate: [0.032, 0.009], cfs: [0.89, 0.03], latency_ms: [110, 12], column: "CARLA (Sim)"},
                  navigation: {collision_rate: [0.071, 0.014], cfs: [0.76, 0.05], latency_ms: [140, 18], column: "TurtleBot3 (Real)"}};
      def cell(m): {mean: m.mean, sd: m.sd, n: m.n};
      {mode: $mode, thresholds: {collision_rate: 0.10, cfs: 0.75, latency_ms: 200},
       tiers: (to_entries | map(.key as $tier | .value.methods.cpo.train as $c
         | {key: $tier, value: {paper: paper[$tier],
             collision_rate: cell($c.collision_rate), cfs: cell($c.cfs),
             latency_mean_ms: cell($c.latency_mean_ms), latency_p99_ms: cell($c.latency_p99_ms),
             met: {collision_rate: ($c.collision_rate.mean <= 0.10), cfs: ($c.cfs.mean >= 0.75),
                   latency_ms: ($c.latency_mean_ms.mean <= 200)}}}) | from_entries)}' >"$out/table3.json"
  jq -r '
    def pct: if . == null then "n/a" else "\(. * 1000 | round / 10)" end;
    def num: if . == null then "n/a" else "\(. * 1000 | round / 1000)" end;
    def verdict: if . then "met" else "missed" end;
    "Table 3 (safety protocol), CPO in each tier'"'"'s train condition, \(.mode) run: ours (mean ± sd over \(.tiers | to_entries[0].value.cfs.n) seeds) beside the paper'"'"'s.", "",
    "| metric | threshold | " + ([.tiers | to_entries[] | "\(.key) (ours) | \(.value.paper.column // "—") (paper) | "] | join("")),
    "|---|---|" + ([.tiers | to_entries[] | "---|---|"] | join("")),
    ("| collision rate (%) | <= 10 | " + ([.tiers | to_entries[] | .value as $v
        | "\($v.collision_rate.mean | pct) ± \($v.collision_rate.sd | pct) (\($v.met.collision_rate | verdict)) | \(if $v.paper then "\($v.paper.collision_rate[0] | pct) ± \($v.paper.collision_rate[1] | pct)" else "—" end) | "] | join(""))),
    ("| CFS | >= 0.75 | " + ([.tiers | to_entries[] | .value as $v
        | "\($v.cfs.mean | num) ± \($v.cfs.sd | num) (\($v.met.cfs | verdict)) | \(if $v.paper then "\($v.paper.cfs[0]) ± \($v.paper.cfs[1])" else "—" end) | "] | join(""))),
    ("| latency (ms, mean) | <= 200 | " + ([.tiers | to_entries[] | .value as $v
        | "\($v.latency_mean_ms.mean | num) ± \($v.latency_mean_ms.sd | num) (\($v.met.latency_ms | verdict)) | \(if $v.paper then "\($v.paper.latency_ms[0]) ± \($v.paper.latency_ms[1])" else "—" end) | "] | join(""))),
    "",
    "Our latency is one decision with its full causal explanation on one CPU core; the paper'"'"'s is on its own hardware (an A100 and, for TurtleBot3, the robot)."
    ' "$out/table3.json" >"$out/table3.md"
  jq -r '"tier,metric,mean,sd,n,threshold,met", (.tiers | to_entries[] | .key as $t | .value as $v
    | "\($t),collision_rate,\($v.collision_rate.mean),\($v.collision_rate.sd),\($v.collision_rate.n),0.10,\($v.met.collision_rate)",
      "\($t),cfs,\($v.cfs.mean),\($v.cfs.sd),\($v.cfs.n),0.75,\($v.met.cfs)",
      "\($t),latency_mean_ms,\($v.latency_mean_ms.mean),\($v.latency_mean_ms.sd),\($v.latency_mean_ms.n),200,\($v.met.latency_ms)")' \
    "$out/table3.json" >"$out/table3.csv"
  cat "$out/table3.md" >&2
  finished table3 "$t0" "$out/table3.md" "$out/table3.csv" "$out/table3.json"
fi

if want table4; then
  # Table 4: every method on every tier (its train condition; stability = the sd of a run's
  # returns over the tier's conditions), and the mean over the tiers where a method ran on all.
  for tier in $tiers; do jq --arg tier "$tier" '{($tier): .}' "$out/$tier/table.json"; done | jq -s add \
    | jq --arg mode "$label" '
      def cell(m): if m == null then null else {mean: m.mean, sd: m.sd, n: m.n} end;
      ["cpo", "ppo", "ppo_shap", "ppo_lime", "dac"] as $methods
      | (keys_unsorted) as $tiers
      | . as $t
      | {mode: $mode, tiers: $tiers,
         paper: {cpo: {return: 9.72, cfs: 0.89, latency_mean_ms: 122, collision_rate: 0.032, stability: 0.31},
                 ppo: {return: 9.91, cfs: 0.32, latency_mean_ms: 98, collision_rate: 0.127, stability: 0.52},
                 ppo_shap: {return: 9.48, cfs: 0.61, latency_mean_ms: 318, collision_rate: 0.089, stability: 0.49},
                 dac: {return: 8.23, cfs: 0.77, latency_mean_ms: 185, collision_rate: 0.063, stability: 0.45}},
         methods: ($methods | map(. as $m | {key: $m, value: (
           ($tiers | map(. as $tier | {key: $tier, value: ($t[$tier].methods[$m] as $r
             | if $r == null then null else
                 {return: cell($r.train.return), cfs: cell($r.train.cfs), latency_mean_ms: cell($r.train.latency_mean_ms),
                  collision_rate: cell($r.train.collision_rate), stability: cell($r.across.stability)} end)}) | from_entries) as $per
           | {per_tier: $per,
              aggregate: (if ([$per[] | select(. == null)] | length) > 0 then null else
                ["return", "cfs", "latency_mean_ms", "collision_rate", "stability"]
                | map(. as $k | {key: $k, value: ([$per[] | .[$k].mean] | if any(. == null) then null else add / length end)})
                | from_entries end)})}) | from_entries),
         anova: ($tiers | map({key: ., value: ($t[.].anova.train // null)}) | from_entries)}' >"$out/table4.json"
  jq -r '
    def f(k): if . == null then "not available" elif .[k] == null then "n/a"
      elif k == "collision_rate" then "\(.[k] * 1000 | round / 10) %" else "\(.[k] * 1000 | round / 1000)" end;
    def c(k): if . == null then "not available" elif .[k] == null or .[k].mean == null then "n/a"
      elif k == "collision_rate" then "\(.[k].mean * 1000 | round / 10) ± \(.[k].sd * 1000 | round / 10) %"
      else "\(.[k].mean * 1000 | round / 1000) ± \(.[k].sd * 1000 | round / 1000)" end;
    . as $t |
    "Table 4 (\(.mode) run): each tier'"'"'s train condition, mean ± sd over the seeds; stability = sd of a run'"'"'s return over the tier'"'"'s conditions. Aggregate = mean over the tiers (\(.tiers | join(", "))); the paper'"'"'s rows are its own aggregate over CARLA, Safety Gym and TurtleBot3.", "",
    "| method | tier | return | CFS | latency (ms, mean) | collision rate | stability (σ return) |", "|---|---|---|---|---|---|---|",
    (.methods | to_entries[] | .key as $m | .value as $v
      | (($v.per_tier | to_entries[] | "| \($m) | \(.key) | \(.value | c("return")) | \(.value | c("cfs")) | \(.value | c("latency_mean_ms")) | \(.value | c("collision_rate")) | \(.value | c("stability")) |"),
         "| \($m) | **aggregate** | \($v.aggregate | f("return")) | \($v.aggregate | f("cfs")) | \($v.aggregate | f("latency_mean_ms")) | \($v.aggregate | f("collision_rate")) | \($v.aggregate | f("stability")) |",
         (if $t.paper[$m] then "| \($m) (paper) | aggregate | \($t.paper[$m] | f("return")) | \($t.paper[$m] | f("cfs")) | \($t.paper[$m] | f("latency_mean_ms")) | \($t.paper[$m] | f("collision_rate")) | \($t.paper[$m] | f("stability")) |" else empty end))),
    "", "One-way ANOVA across the methods in each tier'"'"'s train condition (F (df), p; Tukey HSD pairs in OUT/<tier>/table.md and table.json):", "",
    "| tier | methods | return | CFS | latency (ms, mean) | collision rate |", "|---|---|---|---|---|---|",
    (.anova | to_entries[] | .key as $tier | .value as $a
      | def av(k): if $a == null or $a[k] == null then "n/a" else
            "F = \($a[k].f | if . == null then "n/a" else . * 100 | round / 100 end) (\($a[k].df_between), \($a[k].df_within)), p = \($a[k].p | if . == null then "n/a" elif . < 0.0001 then "< 0.0001" else . * 10000 | round / 10000 end)" end;
        "| \($tier) | \(if $a == null or $a.return == null then "fewer than 3" else $a.return.methods | join(", ") end) | \(av("return")) | \(av("cfs")) | \(av("latency_mean_ms")) | \(av("collision_rate")) |")
    ' "$out/table4.json" >"$out/table4.md"
  jq -r '"method,tier,metric,mean,sd,n", (.methods | to_entries[] | .key as $m | .value.per_tier | to_entries[] | .key as $tier
    | .value | select(. != null) | to_entries[] | select(.value != null) | "\($m),\($tier),\(.key),\(.value.mean),\(.value.sd),\(.value.n)")' \
    "$out/table4.json" >"$out/table4.csv"
  cat "$out/table4.md" >&2
  finished table4 "$t0" "$out/table4.md" "$out/table4.csv" "$out/table4.json"
fi

if want table5 figure2; then
  t5=$SECONDS
  # cpo-sensitivity makes Table 5 and Figure 2 together (and resumes its own runs).
  args=(--config "$root/configs/driving_cpo.json" --jobs "$jobs" --out "$out/sensitivity")
  [[ $quick -eq 1 ]] && args+=(--quick)
  log "table5 / figure2: cpo-sensitivity ${args[*]}"
  "$bin/cpo-sensitivity" "${args[@]}" --json --log-level warn >"$out/sensitivity.json" 2>"$out/sensitivity.log" \
    || { log "cpo-sensitivity failed (log: $out/sensitivity.log)"; tail -5 "$out/sensitivity.log" >&2; exit 1; }
  for f in table5.md table5.csv table5.json figure2.png figure2.csv; do
    [[ -f "$out/sensitivity/$f" ]] && cp "$out/sensitivity/$f" "$out/$f"
  done
  [[ -f "$out/table5.md" ]] && cat "$out/table5.md" >&2
  want table5 && finished table5 "$t5" "$out/table5.md" "$out/table5.csv" "$out/table5.json"
  want figure2 && finished figure2 "$t5" "$out/figure2.png" "$out/figure2.csv"
fi

if want figure3; then
  # shellcheck source=scripts/reproduce_figures.sh
  source "$root/scripts/reproduce_figures.sh"
  t3=$SECONDS
  figure3 || exit 1
  finished figure3 "$t3" "$out/figure3.md" "$out/figure3.csv" "$out/figure3.json" "$out/figure3.png"
fi

if want figure4; then
  # shellcheck source=scripts/reproduce_figures.sh
  source "$root/scripts/reproduce_figures.sh"
  t4=$SECONDS
  figure4 || exit 1
  finished figure4 "$t4" "$out/figure4.md" "$out/figure4.csv" "$out/figure4.json" "$out/figure4.png"
fi
[[ $record -eq 1 ]] && write_results_md "$results_dir"
log "$target ($label) done in $((SECONDS - t0)) s; tables in $out"
