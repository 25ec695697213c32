#!/usr/bin/env bash
# The PPO hyper-parameter sweep on the driving tier (issue 10): each variant is
# configs/driving_ppo.json plus `--set` overrides, trained on sweep seeds that the WeatherShift
# evaluation does not use (default 101 102), evaluated deterministically in `train`, and
# tabulated (return, success, collisions per variant: mean over seeds and each seed's figure).
#
# Usage: scripts/driving_ppo_sweep.sh [--out DIR] [--quick] VARIANTS.tsv
#   VARIANTS.tsv  one variant per line: NAME<TAB>/ptr=value /ptr=value ... ('#' lines skipped)
#   --quick       16,384 steps, 5 episodes, one seed (a smoke run)
# Env: CPO_BUILD_DIR (default build), SWEEP_SEEDS (default "101 102"), SWEEP_STEPS (default
#      1000000), SWEEP_EPISODES (default 100), SWEEP_JOBS (runs at once, one thread each; default 2).
# Writes DIR/sweep.md (the table) and DIR/<variant>-seed<S>/ runs; a rerun keeps finished runs
# and resumes killed ones. Exit status: 0 when every run trained and evaluated, 1 otherwise,
# 2 on bad usage.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${CPO_BUILD_DIR:-$root/build}/bin"

out="$root/runs/driving_ppo_sweep" quick=0 variants=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) [[ $# -ge 2 ]] || { echo "driving_ppo_sweep: --out needs a directory" >&2; exit 2; }; out="$2"; shift ;;
    --quick) quick=1 ;;
    -*) echo "usage: $0 [--out DIR] [--quick] VARIANTS.tsv" >&2; exit 2 ;;
    *) variants="$1" ;;
  esac
  shift
done
[[ -f "$variants" ]] || { echo "driving_ppo_sweep: give a variants file (NAME<TAB>/ptr=value ...)" >&2; exit 2; }
if [[ $quick -eq 1 ]]; then
  seeds=(${SWEEP_SEEDS:-101}); steps="${SWEEP_STEPS:-16384}"; episodes="${SWEEP_EPISODES:-5}"
else
  seeds=(${SWEEP_SEEDS:-101 102}); steps="${SWEEP_STEPS:-1000000}"; episodes="${SWEEP_EPISODES:-100}"
fi
jobs_max="${SWEEP_JOBS:-2}"
command -v jq >/dev/null || { echo "driving_ppo_sweep: jq is needed (scripts/setup.sh installs it)" >&2; exit 2; }
mkdir -p "$out"

names=() overrides=()
while IFS=$'\t' read -r name sets; do
  [[ -z "$name" || "$name" == \#* ]] && continue
  names+=("$name"); overrides+=("$sets")
done <"$variants"

# run NAME "SETS" SEED: train (or resume) and evaluate one run; both steps are skipped when done.
run() {
  local name="$1" sets="$2" seed="$3" dir="$out/$1-seed$3" args=() s
  if [[ ! -s "$dir.train.json" ]]; then
    if [[ -f "$dir/config.json" ]]; then
      "$bin/cpo-train" --resume "$dir" --threads 1 --json --log-level warn >"$dir.train.json.tmp" || return 1
    else
      rm -rf "$dir"
      for s in $sets; do args+=(--set "$s"); done
      "$bin/cpo-train" --config "$root/configs/driving_ppo.json" --seed "$seed" --set "/train/total_steps=$steps" \
        "${args[@]}" --threads 1 --out "$dir" --json --log-level warn >"$dir.train.json.tmp" || return 1
    fi
    mv "$dir.train.json.tmp" "$dir.train.json"
  fi
  if [[ ! -s "$dir/eval-train.json" ]]; then
    "$bin/cpo-eval" --run "$dir" --condition train --episodes "$episodes" --json --log-level warn \
      --out "$dir/eval-train.json.tmp" >/dev/null || return 1
    mv "$dir/eval-train.json.tmp" "$dir/eval-train.json"
  fi
  echo "driving_ppo_sweep: $name seed $seed done" >&2
}

rm -f "$out/.failed"
for i in "${!names[@]}"; do
  for seed in "${seeds[@]}"; do
    while [[ $(jobs -rp | wc -l) -ge $jobs_max ]]; do wait -n || true; done
    { run "${names[$i]}" "${overrides[$i]}" "$seed" || touch "$out/.failed"; } &
  done
done
wait
[[ ! -e "$out/.failed" ]] || { echo "driving_ppo_sweep: a run failed" >&2; exit 1; }

{
  echo "Sweep: ${#seeds[@]} seeds (${seeds[*]}) x $steps steps, deterministic evaluation over $episodes episodes in train."
  echo
  echo "| variant | overrides of configs/driving_ppo.json | return | success | collisions | per seed (return / success / collisions) | training s |"
  echo "|---|---|---|---|---|---|---|"
  for i in "${!names[@]}"; do
    files=() per_seed=""
    for seed in "${seeds[@]}"; do files+=("$out/${names[$i]}-seed$seed/eval-train.json"); done
    jq -rs --arg name "${names[$i]}" --arg sets "${overrides[$i]:-(none)}" \
      --argjson secs "$(jq -s 'map(.global_step / .sps) | add / length | floor' \
        $(for seed in "${seeds[@]}"; do echo "$out/${names[$i]}-seed$seed.train.json"; done))" '
      def r2: . * 100 | round / 100;
      def pct: . * 1000 | round / 10 | tostring + "%";
      "| \($name) | `\($sets)` | \(map(.return.mean) | add / length | r2) | \(map(.success_rate) | add / length | pct) | \(map(.collision_rate) | add / length | pct) | \(map("\(.return.mean | r2) / \(.success_rate | pct) / \(.collision_rate | pct)") | join(", ")) | \($secs) |"
    ' "${files[@]}"
  done
} >"$out/sweep.md"
cat "$out/sweep.md"
