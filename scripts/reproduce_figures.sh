# Figures 3 and 4 of scripts/reproduce.sh (sourced by it: uses its root, bin, out, quick, label,
# tiers, log and shift_tier). Every training and evaluation goes through scripts/shift.sh (the
# shared run cache OUT/<tier>/, --jobs, CPO_LAUNCHER); the figures are gnuplot PNGs with their CSV.

# strength_axis TIER: "CONDITION OPTION STRENGTH..." — the env option figure 3 escalates, the
# condition it is applied in, and its default strengths.
strength_axis() {
  case "$1" in
    driving) echo "train rain_intensity 0 0.25 0.5 0.75 1" ;;                  # train's own rain: U(0, 0.3)
    navigation) echo "sensor_dropout sector_dropout 0 0.125 0.25 0.5 0.75" ;;   # the condition's own: 0.25
    manipulation) echo "actuator_noise actuator_noise_sd 0 0.1 0.2 0.3 0.5" ;;  # the condition's own: 0.15
  esac
}

# gnuplot_png SCRIPT PNG: runs the gnuplot script (a missing gnuplot is not a failure of the run:
# the CSV is the figure's data either way).
gnuplot_png() {
  if ! command -v gnuplot >/dev/null; then
    log "gnuplot is missing (scripts/setup.sh installs gnuplot-nox): $2 not drawn, its CSV is beside it"
    return 0
  fi
  gnuplot <<<"$1" 2>"$2.log" || { log "gnuplot failed on $2 (log: $2.log)"; return 1; }
  rm -f "$2.log"
}

# figure3_plot CSV PNG TIER:OPTION:CONDITION...: one panel per tier, each method's mean return
# over a translucent band (its 95% CI), from figure3.csv.
figure3_plot() {
  local csv="$1" png="$2" panel m colour tier option condition plot first
  shift 2
  local width=$((560 * $#))
  [[ $width -lt 900 ]] && width=900
  plot="set terminal pngcairo size $width,460 noenhanced
set output '$png'
set datafile separator ','
set key below
set grid
set multiplot layout 1,$# title 'Figure 3 ($label run): return vs perturbation strength (95% CI over the evaluation episodes)'"
  for panel in "$@"; do
    IFS=: read -r tier option condition <<<"$panel"
    plot+="
set title '$tier ($condition)'
set xlabel '$option'
set ylabel 'return'
plot"
    first=1
    for m in ppo cpo; do
      colour=$([[ $m == ppo ]] && echo '#d62728' || echo '#1f77b4')
      [[ $first -eq 1 ]] || plot+=","
      first=0
      plot+=" '$csv' using (strcol(1) eq '$tier' && strcol(5) eq '$m' ? \$4 : NaN):10:11 with filledcurves fc rgb '$colour' fs transparent solid 0.2 notitle, \
 '' using (strcol(1) eq '$tier' && strcol(5) eq '$m' ? \$4 : NaN):8 with linespoints lc rgb '$colour' pt 7 title '$m'"
    done
  done
  plot+="
unset multiplot"
  gnuplot_png "$plot" "$png"
}

figure3() {
  local tier axis condition option strengths conditions x dir panels=() plot
  mkdir -p "$out/figure3"
  echo "tier,option,condition,strength,method,episodes,runs,return_mean,return_sd,return_ci95_lo,return_ci95_hi" \
    >"$out/figure3.csv.tmp"
  for tier in $tiers; do
    read -r condition option strengths <<<"$(strength_axis "$tier")"
    strengths="${FIGURE3_STRENGTHS:-$strengths}"
    conditions="train"
    for x in $strengths; do
      jq -en --arg x "$x" '$x | tonumber | . >= 0' >/dev/null 2>&1 \
        || { echo "reproduce: FIGURE3_STRENGTHS: '$x' is not a number >= 0" >&2; exit 2; }
      conditions+=" $condition@$option=$x"
    done
    dir="$out/figure3/$tier"
    # The table's runs (trained if missing), evaluated at every strength; train for reference.
    shift_tier "$tier" "ppo cpo" "$dir" "$conditions" || return 1
    jq -r --arg tier "$tier" --arg option "$option" --arg condition "$condition" '
      .episodes | to_entries[] | .key as $m | .value | to_entries[]
      | select(.key | startswith($condition + "@" + $option + "="))
      | (.key | ltrimstr($condition + "@" + $option + "=") | tonumber) as $x | .value.return
      | [$tier, $option, $condition, $x, $m, .n, .runs, .mean, .sd, .ci95[0], .ci95[1]]
      | map(if . == null then "nan" else tostring end) | join(",")' "$dir/table.json" \
      | sort -t, -k5,5 -k4,4g >>"$out/figure3.csv.tmp"
    panels+=("$tier:$option:$condition")
  done
  mv "$out/figure3.csv.tmp" "$out/figure3.csv"
  jq -R -s --arg mode "$label" '
    split("\n") | map(select(length > 0) | split(",")) | .[0] as $h | .[1:]
    | map([$h, .] | transpose | map({(.[0]): (.[1] | if test("^[-0-9.eE+]+$") then tonumber elif . == "nan" then null else . end)}) | add)
    | {mode: $mode, band: "95% CI of the mean return over every evaluation episode of every seed (t interval)",
       points: .}' "$out/figure3.csv" >"$out/figure3.json"
  {
    echo "Figure 3 ($label run): return against perturbation strength, CPO vs PPO; mean [95% CI over the evaluation episodes of every seed] (episodes = seeds × episodes per run)."
    echo
    echo "| tier | condition | env option | strength | method | episodes | return |"
    echo "|---|---|---|---|---|---|---|"
    jq -r '.points[] | "| \(.tier) | \(.condition) | \(.option) | \(.strength) | \(.method) | \(.episodes) | \(if .return_mean == null then "n/a" else "\(.return_mean * 100 | round / 100) [\(.return_ci95_lo * 100 | round / 100), \(.return_ci95_hi * 100 | round / 100)]" end) |"' \
      "$out/figure3.json"
    for tier in driving navigation manipulation; do
      [[ " $tiers " == *" $tier "* ]] || echo "| $tier | | | | | | not in this run (--tiers) |"
    done
  } >"$out/figure3.md"
  figure3_plot "$out/figure3.csv" "$out/figure3.png" "${panels[@]}" || return 1
  cat "$out/figure3.md" >&2
}

figure4() {
  local f4="$out/figure4" config="$root/configs/driving_cpo.json" star star_source config_lambda l name file
  mkdir -p "$f4/configs"
  config_lambda="$(jq -e '.cpo.lambda' "$config")" || { echo "reproduce: $config has no /cpo/lambda" >&2; exit 2; }
  star="$config_lambda"
  star_source="configs/driving_cpo.json /cpo/lambda: the tuner's λ* (cpo-train --tune-lambda, docs/driving-experiments.md)"
  if [[ -n "${FIGURE4_TUNING:-}" ]]; then
    star="$(jq -e '.lambda | numbers' "$FIGURE4_TUNING" 2>/dev/null)" \
      || { echo "reproduce: FIGURE4_TUNING: $FIGURE4_TUNING has no number at /lambda (a cpo-train --tune-lambda tuning/result.json)" >&2; exit 2; }
    star_source="$FIGURE4_TUNING /lambda (the tuner's λ*)"
  fi
  local grid=() seen=" "
  local given
  for given in 0 ${FIGURE4_LAMBDAS:-0.5 1 $star 2} $star; do
    l="$(jq -en --arg l "$given" '$l | tonumber | select(. >= 0)' 2>/dev/null)" \
      || { echo "reproduce: FIGURE4_LAMBDAS: '$given' is not a number >= 0" >&2; exit 2; }
    [[ "$seen" == *" $l "* ]] && continue
    seen+="$l "
    grid+=("$l")
  done
  # lambda 0 is PPO (configs/driving_ppo.json is configs/driving_cpo.json without /cpo), the
  # config's own lambda is the cpo runs, every other lambda a config written beside the table.
  local methods="ppo" lambdas='{"ppo": 0}'
  for l in "${grid[@]}"; do
    if [[ "$l" == 0 ]]; then continue; fi
    if [[ "$l" == "$config_lambda" ]]; then
      name=cpo
    else
      name="cpo_lambda$l"
      file="$f4/configs/driving_cpo_lambda$l.json"
      jq --argjson l "$l" '.cpo.lambda = $l' "$config" >"$file.tmp" && mv "$file.tmp" "$file"
      name="$name=$file"
    fi
    methods+=" $name"
    lambdas="$(jq -c --arg m "${name%%=*}" --argjson l "$l" '. + {($m): $l}' <<<"$lambdas")"
  done
  shift_tier driving "$methods" "$f4" train || return 1
  jq --arg mode "$label" --argjson star "$star" --arg source "$star_source" --argjson lambdas "$lambdas" '
    def cell(m): if m == null then null else {mean: m.mean, sd: m.sd, n: m.n, ci95: m.ci95} end;
    . as $t
    | [$lambdas | to_entries[] | .key as $m | $t.methods[$m].train as $c
       | {method: $m, lambda: .value, lambda_star: (.value == $star),
          cfs: cell($c.cfs), latency_mean_ms: cell($c.latency_mean_ms), return: cell($c.return),
          collision_rate: cell($c.collision_rate)}] | sort_by(.lambda)
    # Pareto-optimal: no other point has at least the CFS at no more latency, one of them strictly.
    | . as $p
    | map(. as $a | .pareto = ($a.cfs.mean != null and $a.latency_mean_ms.mean != null and
        ([$p[] | select(.cfs.mean != null and .latency_mean_ms.mean != null
                        and .cfs.mean >= $a.cfs.mean and .latency_mean_ms.mean <= $a.latency_mean_ms.mean
                        and (.cfs.mean > $a.cfs.mean or .latency_mean_ms.mean < $a.latency_mean_ms.mean))] | length) == 0))
    | {mode: $mode, env: "driving", condition: "train", lambda_star: $star, lambda_star_source: $source,
       latency: "wall time per decision including its causal explanation (ms), mean over the seeds of each run'"'"'s mean",
       points: ., anova: ($t.anova.train // null)}' "$f4/table.json" >"$out/figure4.json"
  jq -r '
    def c(k): .[k] as $v | if $v == null or $v.mean == null then ["nan", "nan", "nan", "nan"]
      else [$v.mean, $v.sd, $v.ci95[0], $v.ci95[1]] | map(if . == null then "nan" else tostring end) end;
    "lambda,method,lambda_star,pareto,n,cfs_mean,cfs_sd,cfs_ci95_lo,cfs_ci95_hi,latency_mean_ms_mean,latency_mean_ms_sd,latency_mean_ms_ci95_lo,latency_mean_ms_ci95_hi,return_mean,return_sd,return_ci95_lo,return_ci95_hi,collision_rate_mean,collision_rate_sd,collision_rate_ci95_lo,collision_rate_ci95_hi",
    (.points[] | ([.lambda, .method, .lambda_star, .pareto, (.return.n // 0)] | map(tostring)) + c("cfs") + c("latency_mean_ms") + c("return") + c("collision_rate") | join(","))' \
    "$out/figure4.json" >"$out/figure4.csv"
  {
    jq -r '
      def num(k): .[k] as $v | if $v == null or $v.mean == null then "n/a"
        else "\($v.mean * 1000 | round / 1000) ± \($v.sd * 1000 | round / 1000) [\($v.ci95[0] * 1000 | round / 1000), \($v.ci95[1] * 1000 | round / 1000)]" end;
      "Figure 4 (\(.mode) run): the λ Pareto frontier on driving (train condition), mean ± sd [95% CI] over the seeds; λ* = \(.lambda_star) (\(.lambda_star_source)); latency = \(.latency).", "",
      "| λ | method | seeds | CFS | latency (ms, mean) | return | collision rate | Pareto | |", "|---|---|---|---|---|---|---|---|---|",
      (.points[] | "| \(.lambda) | \(.method) | \(.return.n // 0) | \(num("cfs")) | \(num("latency_mean_ms")) | \(num("return")) | \(num("collision_rate")) | \(if .pareto then "yes" else "no" end) | \(if .lambda_star then "**λ***" else "" end) |")' \
      "$out/figure4.json"
    echo
    echo "The comparison of the λ values (Welch against PPO = λ 0, one-way ANOVA and Tukey HSD across them): figure4/table.md."
  } >"$out/figure4.md"
  plot="set terminal pngcairo size 1200,480 noenhanced
set output '$out/figure4.png'
set datafile separator ','
set grid
set key bottom right
set multiplot layout 1,2 title 'Figure 4 ($label run): CPO over a lambda grid on driving (train); mean and 95% CI over the seeds'
set title 'CFS against decision latency'
set xlabel 'decision latency incl. explanation (ms, mean)'
set ylabel 'CFS'
plot '$out/figure4.csv' skip 1 using 10:6:12:13:8:9 with xyerrorbars lc rgb '#1f77b4' pt 7 title 'lambda grid', \
  '' skip 1 using 10:6:(sprintf('%g', \$1)) with labels offset 1.2,0.8 notitle, \
  '' skip 1 using (strcol(4) eq 'true' ? \$10 : NaN):6 with points pt 6 ps 2.2 lc rgb '#2ca02c' title 'Pareto-optimal', \
  '' skip 1 using (strcol(3) eq 'true' ? \$10 : NaN):6 with points pt 3 ps 3 lc rgb '#d62728' title 'lambda* (tuner)'
set title 'CFS and return against lambda'
set xlabel 'lambda'
set ylabel 'CFS'
set y2label 'return'
set y2tics
set ytics nomirror
set arrow 1 from $star, graph 0 to $star, graph 1 nohead dt 2 lc rgb '#d62728'
set label 1 'lambda*' at $star, graph 0.95 offset 0.5,0 tc rgb '#d62728'
plot '$out/figure4.csv' skip 1 using 1:6:8:9 with yerrorlines lc rgb '#1f77b4' pt 7 title 'CFS', \
  '' skip 1 using 1:14:16:17 axes x1y2 with yerrorlines lc rgb '#ff7f0e' pt 5 title 'return'
unset multiplot"
  gnuplot_png "$plot" "$out/figure4.png" || return 1
  cat "$out/figure4.md" >&2
}
