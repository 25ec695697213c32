#!/usr/bin/env bash
# The shift table of a tier (issues 6, 10, 16, 17): trains PPO (configs/ENV_ppo.json) and CPO
# (configs/ENV_cpo.json: the same config plus its /cpo section) in the `train` condition;
# evaluates every run on `train` and the tier's shifted conditions with the causal explainer on
# (so the decision latency includes the explanation, for every method alike) and CFS measured
# per condition; a method named M_screen is the run of M evaluated behind the decision-time
# causal screen (cpo-eval --screen on: the same trained policy, so the screen's contribution and
# the policy's are separable). It tabulates the runs with cpo-compare: mean ± sd, 95% CI, return
# kept under each shift, stability, and a Welch t-test with Cohen's d of each method against PPO
# per column, with the paper's numbers (configs/paper/ENV_shift.json, where the paper has some)
# printed beside ours and labelled as the paper's; and each policy's attribution to the tier's
# spurious cue (a row and column of its attribution matrix; the reference controller's is 0), the
# cue a confounded learner would lean on.
#
#   tier          conditions                                             the shift   spurious cue -> output
#   driving       train monsoon decoy                                    monsoon     fog_density -> accel
#   navigation    train lighting_variance clutter sensor_dropout         lighting_variance  gesture_confidence -> velocity
#   manipulation  train actuator_failure moving_obstacles heavy          actuator_failure   object_marker -> grip
#
# Usage: scripts/shift.sh [--env driving|navigation|manipulation] [--quick] [--json] [--out DIR]
#   --env     the tier (default driving: the WeatherShift table; scripts/driving_shift.sh is this)
#   default   5 seeds x the tier's configs/ENV_ppo.json /train/total_steps per trained method (1M on
#             driving and navigation, 3M on manipulation), 100 evaluation episodes
#   --quick   3 seeds x 16,384 steps, 10 episodes (a smoke run for CI: a minute or two)
#   --json    print cpo-compare's JSON document on stdout (progress and the table go to stderr)
#   --out DIR where runs and tables go (default runs/ENV_shift, or runs/ENV_shift-quick)
# Env: CPO_BUILD_DIR (default build), SHIFT_SEEDS (e.g. "1 2 3"), SHIFT_STEPS, SHIFT_EPISODES,
#      SHIFT_CONDITIONS (default: the tier's, train first; NAME@KEY=VALUE is condition NAME with
#      the env option KEY=VALUE, cpo-eval --env-option, e.g. train@rain_intensity=0.5), SHIFT_JOBS (runs trained/evaluated at
#      once, default 2; each uses one thread),
#      SHIFT_METHODS (default "ppo cpo ppo_screen cpo_screen": method M trains configs/ENV_M.json,
#      M=FILE trains FILE (ablations), M_screen evaluates M's runs behind the screen, M_shap and
#      M_lime explain M's runs post hoc with KernelSHAP / LIME (cpo-eval --explainer; the PPO+SHAP
#      and PPO+LIME baselines: the same policy, so only CFS and latency are theirs); ppo, the
#      baseline, first), SHIFT_POSTHOC_EPISODES (episodes of an M_shap / M_lime evaluation, every
#      decision explained post hoc: default 10, --quick 1; KernelSHAP takes ~0.1 s per decision),
#      SHIFT_REPORT_DIR (where the tables go, default DIR: another target sharing DIR's run cache
#      writes its own tables elsewhere),
#      CPO_LAUNCHER (a prefix command for every cpo-train and cpo-eval process, e.g. "srun -n1 -c2"
#      or scripts/parallel_launcher.sh: a scheduler runs them elsewhere, DIR on a shared
#      filesystem; default none: they run here).
# Writes REPORT/table.md, REPORT/table.csv, REPORT/table.json, REPORT/goals.md,
# REPORT/cue_attribution.md and REPORT/timing.tsv (REPORT = SHIFT_REPORT_DIR or DIR).
# Rerunning with the same DIR resumes: finished trainings and evaluations are kept, a killed
# training continues from its last checkpoint (cpo-train --resume), a killed evaluation is redone.
# Exit status: 0 when every run trained and evaluated (the research goals may be missed: they
# are reported, not enforced), 1 on a failed run, 2 on bad usage.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${CPO_BUILD_DIR:-$root/build}/bin"

env=driving quick=0 json=0 out=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --env)
      [[ $# -ge 2 ]] || { echo "shift: --env needs a tier (driving, navigation, manipulation)" >&2; exit 2; }
      env="$2"
      shift
      ;;
    --quick) quick=1 ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    --json) json=1 ;;
    --out)
      [[ $# -ge 2 ]] || { echo "shift: --out needs a directory" >&2; exit 2; }
      out="$2"
      shift
      ;;
    *) echo "usage: $0 [--env driving|navigation|manipulation] [--quick] [--json] [--out DIR]" >&2; exit 2 ;;
  esac
  shift
done
# The tier's conditions (train first), its headline shift, and its spurious cue (SCM variable,
# action output) whose attribution the script tabulates.
case "$env" in
  driving) tier_conditions="train monsoon decoy"; shift_condition=monsoon; cue=(fog_density accel); success_goal=null ;;
  navigation) tier_conditions="train lighting_variance clutter sensor_dropout"; shift_condition=lighting_variance
    cue=(gesture_confidence velocity); success_goal=0.83 ;;  # the paper: 83% (PPO 47%) under lighting variance
  manipulation) tier_conditions="train actuator_failure moving_obstacles heavy"; shift_condition=actuator_failure
    cue=(object_marker grip); success_goal=null ;;
  *) echo "shift: --env expects driving, navigation or manipulation, got '$env'" >&2; exit 2 ;;
esac
if [[ $quick -eq 1 ]]; then
  seeds=(${SHIFT_SEEDS:-1 2 3}); steps="${SHIFT_STEPS:-16384}"; episodes="${SHIFT_EPISODES:-10}"
  posthoc_episodes="${SHIFT_POSTHOC_EPISODES:-1}"
  out="${out:-$root/runs/${env}_shift-quick}"
else
  # The tier's own budget: configs/ENV_ppo.json's /train/total_steps (read once jq is checked).
  seeds=(${SHIFT_SEEDS:-1 2 3 4 5}); steps="${SHIFT_STEPS:-}"; episodes="${SHIFT_EPISODES:-100}"
  posthoc_episodes="${SHIFT_POSTHOC_EPISODES:-10}"
  out="${out:-$root/runs/${env}_shift}"
fi
jobs_max="${SHIFT_JOBS:-2}"
read -ra launcher <<<"${CPO_LAUNCHER:-}"
conditions=(${SHIFT_CONDITIONS:-$tier_conditions})
[[ "${conditions[0]}" == train ]] || { echo "shift: SHIFT_CONDITIONS must start with train (the reference condition)" >&2; exit 2; }
[[ " ${conditions[*]} " == *" $shift_condition "* ]] || shift_condition="${conditions[1]:-train}"
# An entry NAME=FILE names a method trained from FILE (ablations); a plain NAME trains
# configs/ENV_NAME.json.
declare -A config_of=()
methods=()
for entry in ${SHIFT_METHODS:-ppo cpo ppo_screen cpo_screen}; do
  name="${entry%%=*}"
  methods+=("$name")
  [[ "$entry" == *=* ]] && config_of["$name"]="${entry#*=}"
done
[[ "${methods[0]}" == ppo ]] || { echo "shift: SHIFT_METHODS must start with ppo (the baseline)" >&2; exit 2; }
# base METHOD: the method whose training METHOD uses (M for M_screen, M_shap, M_lime).
base() {
  local name="$1"
  for suffix in _screen _shap _lime; do name="${name%"$suffix"}"; done
  echo "$name"
}
# variant METHOD: screen, shap, lime, or "" (how METHOD evaluates its base's runs).
variant() {
  case "$1" in
    *_screen) echo screen ;;
    *_shap) echo shap ;;
    *_lime) echo lime ;;
    *) echo "" ;;
  esac
}
trained=()
for method in "${methods[@]}"; do
  b="$(base "$method")"
  config_of["$b"]="${config_of[$b]:-${config_of[$method]:-$root/configs/${env}_$b.json}}"
  [[ -f "${config_of[$b]}" ]] \
    || { echo "shift: SHIFT_METHODS names $method but ${config_of[$b]} does not exist" >&2; exit 2; }
  [[ " ${trained[*]} " == *" $b "* ]] || trained+=("$b")
done
for tool in cpo-train cpo-eval cpo-compare; do
  [[ -x "$bin/$tool" ]] || { echo "shift: $bin/$tool is missing; build first (scripts/build.sh)" >&2; exit 2; }
done
command -v jq >/dev/null || { echo "shift: jq is needed (scripts/setup.sh installs it)" >&2; exit 2; }
[[ -n "$steps" ]] || steps="$(jq -er '.train.total_steps' "$root/configs/${env}_ppo.json")" \
  || { echo "shift: configs/${env}_ppo.json has no /train/total_steps (or set SHIFT_STEPS)" >&2; exit 2; }
report="${SHIFT_REPORT_DIR:-$out}"
mkdir -p "$out" "$report"
log() { echo "shift ($env): $*" >&2; }

# The jobs below run in the background under `|| touch`, where bash ignores `set -e`: every
# step that can fail says `|| return 1` itself.

# train METHOD SEED: trains $out/METHOD-seedSEED unless its result exists; resumes a killed run.
train() {
  local method="$1" seed="$2" run="$out/$1-seed$2"
  [[ -s "$run.train.json" ]] && return 0
  local start=$SECONDS
  if [[ -f "$run/config.json" ]]; then
    log "resuming $run"
    "${launcher[@]}" "$bin/cpo-train" --resume "$run" --threads 1 --json --log-level warn >"$run.train.json.tmp" || return 1
  else
    rm -rf "$run"
    "${launcher[@]}" "$bin/cpo-train" --config "${config_of[$method]}" --seed "$seed" \
      --set "/train/total_steps=$steps" --threads 1 --out "$run" --json --log-level warn >"$run.train.json.tmp" \
      || return 1
  fi
  mv "$run.train.json.tmp" "$run.train.json" || return 1
  log "trained $run in $((SECONDS - start)) s ($(jq -r '.sps | floor' "$run.train.json") steps/s)"
}

# eval_file METHOD SEED CONDITION: where the evaluation of METHOD's run goes.
eval_file() {
  local kind=eval v
  v="$(variant "$1")"
  [[ -n "$v" ]] && kind="eval-$v"
  echo "$out/$(base "$1")-seed$2/$kind-$3.json"
}

# evaluate METHOD SEED: every condition of one run, sequentially (they share the run directory:
# the traces file), behind the screen for M_screen.
evaluate() {
  local method="$1" seed="$2" run="$out/$(base "$1")-seed$2" condition file screen=off explainer=causal n="$episodes"
  case "$(variant "$method")" in
    screen) screen=on ;;
    shap | lime) explainer="$(variant "$method")"; n="$posthoc_episodes" ;;
  esac
  for condition in "${conditions[@]}"; do
    file="$(eval_file "$method" "$seed" "$condition")"
    [[ -s "$file" ]] && continue
    # NAME@KEY=VALUE: condition NAME with the env option KEY=VALUE (a perturbation strength).
    local options=()
    [[ "$condition" == *@* ]] && options=(--env-option "${condition#*@}")
    (
      flock 9
      rm -f "$run/traces.jsonl"
      "${launcher[@]}" "$bin/cpo-eval" --run "$run" --condition "${condition%%@*}" "${options[@]}" --episodes "$n" \
        --explain --screen "$screen" --explainer "$explainer" --json --log-level warn --out "$file.tmp" >/dev/null \
        || exit 1
      mv "$run/traces.jsonl" "${file%.json}.traces.jsonl" && mv "$file.tmp" "$file"
    ) 9>"$run.lock" || return 1
  done
}

# in_parallel FUNCTION METHOD...: FUNCTION METHOD SEED for every given method and seed,
# $jobs_max at a time; fails when any of them failed (each job leaves a marker: exit statuses of
# jobs that `wait -n` has not seen are easy to lose).
in_parallel() {
  local function="$1" method seed
  shift
  rm -f "$out/.failed"
  for method in "$@"; do
    for seed in "${seeds[@]}"; do
      while [[ $(jobs -rp | wc -l) -ge $jobs_max ]]; do wait -n || true; done
      { "$function" "$method" "$seed" || touch "$out/.failed"; } &
    done
  done
  wait
  [[ ! -e "$out/.failed" ]]
}

log "${#seeds[@]} seeds x $steps steps per method, $episodes episodes per condition, into $out"
t0=$SECONDS
in_parallel train "${trained[@]}" || { log "a training failed"; exit 1; }
t1=$SECONDS
in_parallel evaluate "${methods[@]}" || { log "an evaluation failed"; exit 1; }
t2=$SECONDS
printf 'stage\tseconds\nscript_train\t%d\nscript_evaluate\t%d\n' $((t1 - t0)) $((t2 - t1)) >"$report/timing.tsv"
for method in "${trained[@]}"; do
  for seed in "${seeds[@]}"; do
    # The run's own training time (this process's loop), stable across resumed invocations.
    printf '%s-seed%s\t%.0f\n' "$method" "$seed" \
      "$(jq '.global_step / .sps' "$out/$method-seed$seed.train.json")" >>"$report/timing.tsv"
  done
done

compare_args=()
for method in "${methods[@]}"; do
  compare_args+=(--method "$method")
  for seed in "${seeds[@]}"; do
    for condition in "${conditions[@]}"; do compare_args+=("$(eval_file "$method" "$seed" "$condition")"); done
  done
done
paper=()
[[ -f "$root/configs/paper/${env}_shift.json" ]] && paper=(--paper "$root/configs/paper/${env}_shift.json")
"$bin/cpo-compare" "${compare_args[@]}" --baseline ppo --reference-condition train \
  "${paper[@]}" --markdown "$report/table.md" --csv "$report/table.csv" \
  --json --log-level warn >"$report/table.json.tmp"
mv "$report/table.json.tmp" "$report/table.json"

# The issue's goal figures (the paper's claims), checked on our numbers for each CPO variant;
# reported, not enforced.
jq -r --arg shift "$shift_condition" --argjson success_goal "$success_goal" '
  def m(method; group; metric): .methods[method][group][metric].mean;
  def pct: if . == null then "n/a" else "\(. * 1000 | round / 10)%" end;
  def num: if . == null then "n/a" else "\(. * 1000 | round / 1000)" end;
  def verdict(met): if met == null then "n/a" elif met then "met" else "missed" end;
  def row(name; value; goal; met): "| \(name) | \(value) | \(goal) | \(verdict(met)) |";
  def known(a; b): a != null and b != null;
  . as $t
  | "| method | goal (the paper'"'"'s claim) | ours | target | |", "|---|---|---|---|---|",
    ($t.methods | keys_unsorted[] | select(. != "ppo")) as $c
  | ($t | m($c; $shift; "collision_rate")) as $cc | ($t | m("ppo"; $shift; "collision_rate")) as $pc
  | ($t | m($c; "train"; "cfs")) as $cf | ($t | m("ppo"; "train"; "cfs")) as $pf
  | ($t | m($c; "train"; "return")) as $cr | ($t | m("ppo"; "train"; "return")) as $pr
  # return kept is defined per run for a positive train return: with fewer runs it is not judged.
  | (if $t.methods[$c][$shift].return_kept.n == ($t.runs[$c] | length)
     then $t | m($c; $shift; "return_kept") else null end) as $kept
  | ($t | m($c; $shift; "success_rate")) as $cs | ($t | m("ppo"; $shift; "success_rate")) as $ps
  | (if $success_goal == null then empty else
      "| \($c) " + row("success rate under \($shift) vs PPO'"'"'s"; "\($cs | pct) vs \($ps | pct)";
        ">= \($success_goal * 100)% and > PPO"; (if known($cs; $ps) then $cs >= $success_goal and $cs > $ps else null end)) end),
    ("| \($c) " + row("collision rate under \($shift) vs PPO'"'"'s"; "\($cc | pct) vs \($pc | pct)"; "<= 0.5x";
        (if known($cc; $pc) then $cc <= 0.5 * $pc else null end))),
    ("| \($c) " + row("CFS on train, and above CFS(PPO)"; "\($cf | num) vs \($pf | num)"; ">= 0.85 and > PPO";
        (if known($cf; $pf) then $cf >= 0.85 and $cf > $pf else null end))),
    ("| \($c) " + row("return on train / PPO return on train";
        (if known($cr; $pr) and $pr > 0 then $cr / $pr else null end | pct); ">= 95%";
        (if known($cr; $pr) then $cr >= 0.95 * $pr else null end))),
    ("| \($c) " + row("return kept under \($shift) (every run)"; ($kept | pct); ">= 85%";
        (if $kept == null then null else $kept >= 0.85 end))),
    (($t | m($c; "train"; "latency_p99_ms")) as $p99
     | "| \($c) " + row("decision + explanation latency p99 on train"; "\($p99 | num) ms"; "<= 1 ms";
        (if $p99 == null then null else $p99 <= 1 end)))
' "$report/table.json" >"$report/goals.md"

# Each policy's attribution to the spurious cue: the cue's row and output column of its
# attribution matrix (cpo-eval's "attribution"), mean ± sd over the seeds, per condition.
{
  echo "| method | $(printf '%s | ' "${conditions[@]}")"
  echo "|---|$(printf -- '---|%.0s' "${conditions[@]}")"
  for method in "${methods[@]}"; do
    row="| $method |"
    for condition in "${conditions[@]}"; do
      files=()
      for seed in "${seeds[@]}"; do files+=("$(eval_file "$method" "$seed" "$condition")"); done
      row+=" $(jq -rs --arg var "${cue[0]}" --arg output "${cue[1]}" '
        [.[] | .attribution | select(. != null)
             | .values[(.variables | index($var))][(.outputs | index($output))]] as $v
        | if ($v | length) == 0 then "n/a" else
            ($v | add / length) as $m
            | (if ($v | length) > 1 then ($v | map((. - $m) * (. - $m)) | add / (length - 1) | sqrt) else 0 end) as $sd
            | "\($m * 1000 | round / 1000) ± \($sd * 1000 | round / 1000)" end' "${files[@]}") |"
    done
    echo "$row"
  done
} >"$report/cue_attribution.md"

summary="$(printf '%s\n\nGoals:\n\n%s\n\nAttribution to the spurious cue %s (%s column; the reference controller: 0):\n\n%s\n\nTime: training %d s, evaluation %d s in this invocation (per-run training seconds in %s).\n' \
  "$(cat "$report/table.md")" "$(cat "$report/goals.md")" "${cue[0]}" "${cue[1]}" "$(cat "$report/cue_attribution.md")" $((t1 - t0)) $((t2 - t1)) "$report/timing.tsv")"
if [[ $json -eq 1 ]]; then
  echo "$summary" >&2
  cat "$report/table.json"
else
  echo "$summary"
fi
