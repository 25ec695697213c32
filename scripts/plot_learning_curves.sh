#!/usr/bin/env bash
# Plots charts/episodic_return against env steps for one or more run directories into one PNG
# (e.g. the seeds of a benchmark). Usage: scripts/plot_learning_curves.sh OUT.png RUN_DIR...
set -euo pipefail
if [[ $# -lt 2 ]]; then
  echo "usage: $0 OUT.png RUN_DIR..." >&2
  exit 2
fi
command -v gnuplot >/dev/null || { echo "plot_learning_curves: gnuplot is not installed (apt-get install gnuplot-nox)" >&2; exit 1; }
png="$1"
shift
plots=()
for run in "$@"; do
  csv="$run/metrics.csv"
  [[ -f "$csv" ]] || { echo "plot_learning_curves: $csv does not exist" >&2; exit 2; }
  # Columns by number: gnuplot joins lines across 'nan' cells (iterations without an episode end).
  column="$(head -1 "$csv" | tr ',' '\n' | grep -nx 'charts/episodic_return' | cut -d: -f1)"
  [[ -n "$column" ]] || { echo "plot_learning_curves: $csv has no charts/episodic_return column" >&2; exit 2; }
  plots+=("'$csv' using 1:$column with lines linewidth 2 title '$(basename "$run")'")
done
joined="$(printf '%s, ' "${plots[@]}")"
gnuplot <<GNUPLOT
set terminal pngcairo size 1000,560 noenhanced
set output '$png'
set datafile separator ','
set datafile columnheaders
set datafile missing 'nan'
set title 'episodic return'
set xlabel 'env steps'
set grid
set key bottom right
plot ${joined%, }
GNUPLOT
echo "$png"
