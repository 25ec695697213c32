#!/usr/bin/env bash
# The main job: set-up, build, then train the default experiment and evaluate it.
#   scripts/demo.sh [CONFIG.json] [extra cpo-train options...]
# Writes the run directory runs/demo-<config name>/ and prints the evaluation as JSON on stdout.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
config="${1:-$root/configs/cartpole_ppo.json}"
shift || true
"$root/scripts/setup.sh"
"$root/scripts/build.sh" -DCPO_BUILD_TESTS=OFF
bin="${CPO_BUILD_DIR:-$root/build}/bin"
run="$root/runs/demo-$(basename "$config" .json)"
rm -rf "$run"
"$bin/cpo-train" --config "$config" --out "$run" "$@"
"$bin/cpo-eval" --run "$run" --episodes 20 --deterministic --json
