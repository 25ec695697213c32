#!/usr/bin/env bash
# PPO calibration benchmark (issue 3): trains and evaluates the published-result configs and
# prints returns and whole-loop throughput (env + inference + update, env steps/s).
#   CartPole-v1: 5 seeds x 100k steps, deterministic eval over 100 episodes, goal >= 475 each
#   Pendulum-v1: 5 seeds x 300k steps, deterministic eval over 100 episodes, goal >= -250 each
#   Throughput on 2 threads for both (goal >= 20000 steps/s on CartPole), and the GRU configs'.
# Usage: scripts/bench_ppo.sh [--quick]   (--quick: 2 seeds, 20 eval episodes, short GRU runs)
#        scripts/bench_ppo.sh --driving-loop   issue 13 goal 3: bench_driving_ppo_loop on configs/driving_ppo.json,
#          the whole training loop vs env stepping + inference alone, one thread, side by side (goal ratio <= 3)
#        scripts/bench_ppo.sh --cartpole-peer  issue 13 goal 2: configs/cartpole_ppo_peer.json (the PyTorch
#          peer's hyper-parameters, 20 epochs), 100k steps on 2 threads x 5 seeds: wall seconds (goal <= 1.5 s)
#          and the deterministic return over 100 episodes (goal >= 475)
#        scripts/bench_ppo.sh --gru            issue 13 goal 4: configs/paper_gru_ppo.json throughput, 2 threads
#        scripts/bench_ppo.sh --pendulum-rltools [RLTOOLS_BENCH]   issue 13 goal 1: configs/pendulum_ppo_rltools.json
#          (RLtools' Pendulum PPO hyper-parameters), 5 seeds x 300k steps on 1 thread: wall seconds of training and
#          the deterministic return over 100 episodes (goal >= -250 each); with RLTOOLS_BENCH (RLtools' own
#          rl_environments_pendulum_ppo_benchmark, built outside the repository, docs/pendulum-vs-rltools.md) it
#          runs beside each seed, alternately, and the ratio of the median training times is printed (goal <= 1.0)
# Env: CPO_BUILD_DIR (default build), BENCH_OUT (default runs/bench_ppo-<UTC time>), BENCH_THREADS (2).
# Exit status: 0 when every goal is met, 1 otherwise.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${CPO_BUILD_DIR:-$root/build}/bin"
threads="${BENCH_THREADS:-2}"
out="${BENCH_OUT:-$root/runs/bench_ppo-$(date -u +%Y%m%d-%H%M%S)}"
seeds=(1 2 3 4 5)
episodes=100
gru_steps=20480
paper_steps=8192
mode="${1:-}"
if [[ "$mode" == "--driving-loop" ]]; then
  "${CPO_BUILD_DIR:-$root/build}/bin/bench_driving_ppo_loop" --benchmark_counters_tabular=true
  exit $?
fi
if [[ "$mode" == "--pendulum-rltools" ]]; then
  mkdir -p "$out"
  peer="${2:-}"
  fail=0
  : >"$out/pendulum_rltools.tsv"
  for seed in 1 2 3 4 5; do
    run="$out/pendulum_rltools-seed$seed"
    start=$(date +%s.%N)
    "$bin/cpo-train" --config "$root/configs/pendulum_ppo_rltools.json" --seed "$seed" --threads 1 --out "$run" \
      --json --log-level warn >"$run.train.json"
    end=$(date +%s.%N)
    "$bin/cpo-eval" --run "$run" --episodes 100 --deterministic --json --log-level warn >"$run.eval.json"
    peer_seconds=""
    if [[ -n "$peer" ]]; then
      # RLtools prints "Time: 5.986s" for its training loop (its final 1000-episode evaluation is not timed).
      peer_seconds="$("$peer" | sed -n 's/^Time: \([0-9.]*\)s$/\1/p')"
    fi
    python3 - "$run.train.json" "$run.eval.json" "$start" "$end" "$seed" "$peer_seconds" "$out/pendulum_rltools.tsv" <<'PY'
import json, sys
t = json.load(open(sys.argv[1])); e = json.load(open(sys.argv[2]))
wall = float(sys.argv[4]) - float(sys.argv[3]); peer = sys.argv[6]
ok = e['return']['mean'] >= -250
print('pendulum_rltools seed %s: %.2f s wall (process), %.0f env steps/s (loop), return %.1f %s%s' % (
    sys.argv[5], wall, t['sps'], e['return']['mean'], 'met' if ok else 'MISSED',
    ('; RLtools %.2f s' % float(peer)) if peer else ''))
open(sys.argv[7], 'a').write('%s\t%.3f\t%.1f\t%s\n' % (sys.argv[5], wall, e['return']['mean'], peer or 'nan'))
PY
  done
  python3 - "$out/pendulum_rltools.tsv" <<'PY'
import statistics, sys
rows = [l.split('\t') for l in open(sys.argv[1]).read().split('\n') if l]
ours = statistics.median(float(r[1]) for r in rows)
missed = sum(float(r[2]) < -250 for r in rows)
peer = [float(r[3]) for r in rows if r[3] != 'nan']
line = 'pendulum_rltools: median %.2f s to a solved policy' % ours
if peer:
    line += ', RLtools median %.2f s: ratio %.2f (goal <= 1.0: %s)' % (statistics.median(peer), ours / statistics.median(peer),
                                                                    'met' if ours <= statistics.median(peer) else 'MISSED')
print(line); print('seeds below -250: %d' % missed)
sys.exit(1 if missed or (peer and ours > statistics.median(peer)) else 0)
PY
  exit $?
fi
if [[ "$mode" == "--cartpole-peer" || "$mode" == "--gru" ]]; then
  mkdir -p "$out"
  if [[ "$mode" == "--gru" ]]; then
    "$bin/cpo-train" --config "$root/configs/paper_gru_ppo.json" --threads "$threads" --set "/train/total_steps=$paper_steps" \
      --out "$out/paper_gru" --json --log-level warn >"$out/paper_gru.train.json"
    python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print('paper_gru_ppo: %d steps, %.0f env steps/s' % (d['global_step'], d['sps']))" \
      "$out/paper_gru.train.json"
    exit 0
  fi
  fail=0
  for seed in 1 2 3 4 5; do
    run="$out/cartpole_peer-seed$seed"
    start=$(date +%s.%N)
    "$bin/cpo-train" --config "$root/configs/cartpole_ppo_peer.json" --seed "$seed" --threads "$threads" --out "$run" \
      --json --log-level warn >"$run.train.json"
    end=$(date +%s.%N)
    "$bin/cpo-eval" --run "$run" --episodes 100 --deterministic --json --log-level warn >"$run.eval.json"
    line="$(python3 -c "
import json,sys
t=json.load(open(sys.argv[1])); e=json.load(open(sys.argv[2])); wall=float(sys.argv[4])-float(sys.argv[3])
ok = wall <= 1.5 and e['return']['mean'] >= 475
print('cartpole_peer seed %s: %.2f s wall (process), %.0f env steps/s (loop), return %.1f  %s' % (sys.argv[5], wall, t['sps'], e['return']['mean'], 'met' if ok else 'MISSED'))
" "$run.train.json" "$run.eval.json" "$start" "$end" "$seed")"
    echo "$line"
    [[ "$line" == *MISSED* ]] && fail=$((fail + 1))
  done
  echo "goals missed: $fail"
  [[ $fail -eq 0 ]]
  exit $?
fi
if [[ "$mode" == "--quick" ]]; then
  seeds=(1 2)
  episodes=20
  gru_steps=4096
  paper_steps=2048
elif [[ $# -gt 0 ]]; then
  echo "usage: $0 [--quick]" >&2
  exit 2
fi
for tool in "$bin/cpo-train" "$bin/cpo-eval"; do
  [[ -x "$tool" ]] || { echo "bench_ppo: $tool is missing; build first (scripts/build.sh)" >&2; exit 2; }
done
command -v python3 >/dev/null || { echo "bench_ppo: python3 is needed to read the JSON results" >&2; exit 2; }
mkdir -p "$out"
json_field() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval('d'+sys.argv[2]))" "$@"; }

failures=0
summary="$out/summary.tsv"
printf 'config\tseed\tsteps\treturn_mean\treturn_sd\tsps\tgoal\tmet\n' >"$summary"

# bench CONFIG GOAL: trains every seed, evaluates it, checks return >= GOAL.
bench() {
  local config="$1" goal="$2" name
  name="$(basename "$config" .json)"
  for seed in "${seeds[@]}"; do
    local run="$out/$name-seed$seed"
    "$bin/cpo-train" --config "$config" --seed "$seed" --threads "$threads" --out "$run" --json \
      --log-level warn >"$run.train.json"
    "$bin/cpo-eval" --run "$run" --episodes "$episodes" --deterministic --json --log-level warn >"$run.eval.json"
    local steps sps mean sd met
    steps="$(json_field "$run.train.json" "['global_step']")"
    sps="$(json_field "$run.train.json" "['sps']")"
    mean="$(json_field "$run.eval.json" "['return']['mean']")"
    sd="$(json_field "$run.eval.json" "['return']['sd']")"
    met="$(python3 -c "print('yes' if $mean >= $goal else 'no')")"
    [[ "$met" == yes ]] || failures=$((failures + 1))
    printf '%s\t%s\t%s\t%.2f\t%.2f\t%.0f\t%s\t%s\n' "$name" "$seed" "$steps" "$mean" "$sd" "$sps" "$goal" "$met" \
      | tee -a "$summary"
  done
}

# throughput CONFIG STEPS: the whole training loop's env steps/s on $threads threads.
throughput() {
  local config="$1" steps="$2" name run
  name="$(basename "$config" .json)"
  run="$out/$name-throughput"
  "$bin/cpo-train" --config "$config" --threads "$threads" --set "/train/total_steps=$steps" --out "$run" --json \
    --log-level warn >"$run.train.json"
  printf '%s\t-\t%s\t-\t-\t%.0f\t-\t-\n' "$name" "$(json_field "$run.train.json" "['global_step']")" \
    "$(json_field "$run.train.json" "['sps']")" | tee -a "$summary"
}

echo "bench_ppo: results in $out (threads $threads)" >&2
bench "$root/configs/cartpole_ppo.json" 475
bench "$root/configs/pendulum_ppo.json" -250
throughput "$root/configs/cartpole_gru_ppo.json" "$gru_steps"
throughput "$root/configs/paper_gru_ppo.json" "$paper_steps"

cartpole_sps="$(awk -F'\t' '$1=="cartpole_ppo" {s+=$6; n++} END {printf "%.0f", s/n}' "$summary")"
pendulum_sps="$(awk -F'\t' '$1=="pendulum_ppo" {s+=$6; n++} END {printf "%.0f", s/n}' "$summary")"
echo
echo "CartPole-v1 mean throughput: $cartpole_sps env steps/s (goal >= 20000)"
echo "Pendulum-v1 mean throughput: $pendulum_sps env steps/s"
if (( cartpole_sps < 20000 )); then failures=$((failures + 1)); fi
echo "goals missed: $failures"
[[ $failures -eq 0 ]]
