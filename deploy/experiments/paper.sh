#!/usr/bin/env bash
# Reproduces the paper's study end to end on this machine with the distributed service:
#   1. the baseline MLP trained with PPO (paper_baseline preset), 3M env steps;
#   2. the 1-, 2- and 4-head ego-attention models, each pre-trained by imitation of the trained
#      baseline, then PPO, 3M env steps each (same seeds);
#   3. optionally (--seeds 3) two more seeds of the baseline and of the 2-head model;
#   4. every final model on the same 100 fixed-seed evaluation episodes (Figure 6), attention traces
#      and explainability (Figures 7, 8) and the causal analyses (Figures 9, 10) of the 2-head model;
#   5. the reward-over-training figure (Figure 5) and the tables behind docs/reproduction.md;
#   6. the report folder (--report, default OUT/report): every figure with its CSV, the final
#      checkpoints, the configs, and numbers.md (deploy/experiments/paper_numbers.py), which is
#      what docs/reproduction.md quotes (docs/reproduction/ is this folder from our run).
# Each stage is skipped when its output is complete and resumed when it was interrupted, so the
# script can be run again after a stop.
#
#   deploy/experiments/paper.sh [--out runs/paper] [--steps 3000000] [--imitation-steps 200000]
#                               [--seeds 1|3] [--episodes 100] [--actors 2] [--report DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin="$here/build/bin"
out="$here/runs/paper"
steps=3000000
imitation_steps=200000
seeds=1
episodes=100
actors=2
eval_seed=1000
report=""

while (($#)); do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --imitation-steps) imitation_steps=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --actors) actors=$2; shift 2 ;;
    --report) report=$2; shift 2 ;;
    -h|--help) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "paper.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
report=${report:-$out/report}
mkdir -p "$out/configs" "$out/eval" "$out/figures"
log() { echo "[paper.sh $(date +%H:%M:%S)] $*" >&2; }
for b in avdrl-learner avdrl-actor avdrl-evaluator; do
  [ -x "$bin/$b" ] || { echo "paper.sh: $bin/$b missing: run scripts/setup.sh first" >&2; exit 1; }
done

# The PPO env steps a run dir's latest checkpoint reached (0 if none).
reached() {
  local ck="$1/checkpoints/latest.pb"
  [ -f "$ck" ] || { echo 0; return; }
  protoc --decode=avdrl.proto.Checkpoint -I "$here/proto" "$here/proto/checkpoint.proto" <"$ck" |
    sed -n 's/^ *env_steps: \([0-9]*\)$/\1/p' | head -1 | sed 's/^$/0/'
}

# Writes the config of one model: <name> <preset file> <seed> [<heads> <expert checkpoint>].
make_config() {
  local name=$1 preset=$2 seed=$3 heads=${4:-} expert=${5:-}
  local cfg="$out/configs/$name.pbtxt"
  sed -e "s/total_env_steps: [0-9]*/total_env_steps: $steps/" -e "s/seed: [0-9]*/seed: $seed/" \
    "$here/deploy/configs/$preset.pbtxt" >"$cfg"
  if [ -n "$heads" ]; then
    sed -i "s/attention_heads: [0-9]*/attention_heads: $heads/" "$cfg"
    # The two-stage training: imitation of the trained baseline, then PPO.
    sed -i "s|^train {|train {\n  expert_checkpoint: \"$expert\"\n  imitation_env_steps: $imitation_steps|" "$cfg"
  fi
  echo "$cfg"
}

# Trains one model with the service (learner + actors on this machine), resuming if interrupted.
train() {
  local name=$1 cfg=$2 dir="$out/$1"
  local have
  have=$(reached "$dir")
  if [ "$have" -ge "$steps" ]; then
    log "$name: trained ($have env steps), skipping"
    return
  fi
  local resume=()
  [ -f "$dir/checkpoints/latest.pb" ] && resume=(--resume)
  log "$name: training to $steps env steps ${resume[*]:+(resuming at $have)}"
  local t0 t1
  t0=$(date +%s)
  "$here/deploy/local/run.sh" --config "$cfg" --run-dir "$dir" --actors "$actors" --no-eval \
    "${resume[@]}" --port-base 5655 >"$out/$name.train.log" 2>&1
  t1=$(date +%s)
  echo "$((t1 - t0))" >>"$dir/wall_seconds"
  log "$name: done in $((t1 - t0)) s"
}

evaluate() {
  local name=$1
  local dir="$out/eval/$name"
  if [ -f "$dir/summary.json" ]; then
    log "eval $name: done, skipping"
    return
  fi
  log "eval $name: $episodes episodes from seed $eval_seed"
  "$bin/avdrl-evaluator" run --checkpoint "$out/$name/checkpoints/latest.pb" --episodes "$episodes" \
    --seed "$eval_seed" --label "$name" --out "$dir" --quiet >"$out/eval/$name.log" 2>&1
}

# --- Training --------------------------------------------------------------------------------
train baseline "$(make_config baseline paper_baseline 0)"
expert="$out/baseline/checkpoints/latest.pb"
for h in 1 2 4; do
  train "attention$h" "$(make_config "attention$h" paper 0 "$h" "$expert")"
done
if ((seeds > 1)); then
  for s in $(seq 1 $((seeds - 1))); do
    train "baseline-s$s" "$(make_config "baseline-s$s" paper_baseline "$s")"
    train "attention2-s$s" "$(make_config "attention2-s$s" paper "$s" 2 "$out/baseline-s$s/checkpoints/latest.pb")"
  done
fi

# --- Evaluation ------------------------------------------------------------------------------
models=(baseline attention1 attention2 attention4)
for m in "${models[@]}"; do evaluate "$m"; done
if ((seeds > 1)); then
  for s in $(seq 1 $((seeds - 1))); do evaluate "baseline-s$s"; evaluate "attention2-s$s"; done
fi
if [ ! -f "$out/compare/index.html" ]; then
  log "compare: Figure 6"
  "$bin/avdrl-evaluator" compare "${models[@]/#/$out/eval/}" --labels "${models[@]}" \
    --out "$out/compare" >"$out/compare.log" 2>&1
fi
if [ ! -f "$out/causal/done" ] && "$bin/avdrl-evaluator" causal --help >/dev/null 2>&1; then
  log "causal: ICD / TS-ICD on the 2-head model's attention (Figures 9, 10)"
  "$bin/avdrl-evaluator" causal --trace "$out/eval/attention2" --out "$out/causal" \
    >"$out/causal.log" 2>&1 && touch "$out/causal/done"
fi
# The paper analyses head 1; head 2 (which attends to the ego) as a sensitivity check.
if [ ! -f "$out/causal_head2/done" ] && "$bin/avdrl-evaluator" causal --help >/dev/null 2>&1; then
  log "causal: the same on head 2"
  "$bin/avdrl-evaluator" causal --trace "$out/eval/attention2" --head 2 --out "$out/causal_head2" \
    >"$out/causal_head2.log" 2>&1 && touch "$out/causal_head2/done"
fi

# --- Figure 5: reward over training ----------------------------------------------------------
curves="$out/figures/reward_curves.csv"
{
  echo "model,env_steps,ep_return_mean100"
  for m in "${models[@]}"; do
    # A resumed run repeats the versions after its last checkpoint: the later row of a version wins.
    awk -F, -v m="$m" 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
      $col["phase"] == 2 && $col["ep_return_mean100"] != "nan" {
        v = $col["policy_version"] + 0; row[v] = m "," $col["env_steps"] "," $col["ep_return_mean100"]
        if (v > last) last = v }
      END { for (v = 0; v <= last; v++) if (v in row) print row[v] }' "$out/$m/metrics.csv"
  done
} >"$curves"
if command -v gnuplot >/dev/null; then
  for fmt in svg png; do
    term=$([ $fmt = svg ] && echo "svg size 900,500" || echo "pngcairo size 900,500")
    gnuplot <<EOF
set terminal $term
set output "$out/figures/reward_curves.$fmt"
set datafile separator ","
set title "Episode return (mean of the last 100 episodes) over PPO training"
set xlabel "PPO environment steps"
set ylabel "episode return"
set key bottom right
set grid
plot for [m in "${models[*]}"] "< grep '^".m.",' $curves" using 2:3 with lines lw 2 title m
EOF
  done
fi
# --- The report folder ------------------------------------------------------------------------
log "report: $report"
mkdir -p "$report"/{figures,checkpoints,configs}
cp "$out"/figures/reward_curves.{csv,png} "$report/figures/"
for f in fig6.png fig6_metrics.csv compare_summary.csv paired_differences.csv; do
  cp "$out/compare/$f" "$report/figures/$f"
done
ex="$out/eval/attention2/explain"
for f in "$ex"/spatial_h*.png "$ex"/spatial_correlation.csv "$ex"/spatial_points_*.csv "$ex"/temporal_mean_*.png \
         "$ex"/temporal_mean_*.csv "$ex"/head_summary.png "$ex"/head_summary.csv "$ex"/lane_changes.csv; do
  [ -f "$f" ] && cp "$f" "$report/figures/attention2_$(basename "$f")"
done
first_temporal=$(ls "$ex"/temporal_ep*.png 2>/dev/null | head -1 || true)
[ -n "$first_temporal" ] && cp "$first_temporal" "${first_temporal%.png}.csv" "$report/figures/" 2>/dev/null || true
for c in causal causal_head2; do
  [ -d "$out/$c" ] || continue
  cp "$out/$c/causal_summary.csv" "$report/figures/${c}_summary.csv"
  cp "$out/$c/causal_edges.csv" "$report/figures/${c}_edges.csv"
  for d in "$out/$c"/*/; do
    [ -f "$d/pag.png" ] && cp "$d/pag.png" "$report/figures/${c}_$(basename "$d").png"
    [ -f "$d/pag.csv" ] && cp "$d/pag.csv" "$report/figures/${c}_$(basename "$d")_pag.csv"
  done
done
extra=()
if ((seeds > 1)); then
  for s in $(seq 1 $((seeds - 1))); do extra+=("baseline-s$s" "attention2-s$s"); done
fi
for m in "${models[@]}" "${extra[@]}"; do
  cp "$out/$m/checkpoints/latest.pb" "$report/checkpoints/$m.pb"
  cp "$out/configs/$m.pbtxt" "$report/configs/$m.pbtxt"
done
python3 "$here/deploy/experiments/paper_numbers.py" "$out" "${models[@]}" >"$report/numbers.md"

log "all done: $out (figures in $out/figures, comparison in $out/compare, evaluations in $out/eval)"
