#!/usr/bin/env bash
# Reproduces the paper's study end to end on this machine with the distributed service:
#   1. for each seed s (5 by default): the baseline MLP trained with PPO (preset paper_baseline), 3M env steps,
#      then the 1-, 2- and 4-head ego-attention models (preset paper), each pre-trained by imitation
#      of the seed's trained baseline, then PPO, 3M env steps; run dirs OUT/<model>-s<seed>;
#   2. every final model, and the scripted IDM ego, on the same 100 fixed-seed evaluation episodes,
#      and the competence check (OUT/competence.csv: every model against the IDM ego);
#   3. the study over seeds (avdrl-evaluator study: means over seeds with intervals, each
#      attention model against the baseline by Welch's test over seeds, Figure 6 with the seed
#      means and the IDM row: OUT/study), Figure 5 as the mean return over training with a band
#      over seeds per model (avdrl-evaluator curves: OUT/curves); Figure 6 of the seed-0 models
#      (OUT/compare); explainability (Figures 7, 8: every evaluation folder's explain/) and the
#      causal analyses (Figures 9, 10) of the 2-head model on every seed (OUT/causal_seeds/s<seed>,
#      heads 1 and 2), the seed-0 model's ICD edges at the ego tested by intervention;
#   4. the report folder (--report, default OUT/report): every figure with its CSV, the final
#      checkpoints (<model>-s<seed>.pb), the configs, and numbers.md
#      (deploy/experiments/paper_numbers.py), which is what docs/reproduction.md quotes.
# Each stage is skipped when its output is complete and resumed when it was interrupted, so the
# script can be run again after a stop. --sb3 trains with the first reproduction's presets
# (paper_sb3, paper_sb3_baseline: Stable-Baselines3's PPO defaults) instead of the tuned ones.
#
#   deploy/experiments/paper.sh [--out runs/paper] [--steps 3000000] [--imitation-steps 200000]
#                               [--seeds 5] [--episodes 100] [--actors 2] [--report DIR] [--sb3]
#                               [--no-dagger]
# --no-dagger: the attention models imitate with the expert driving (the first check-in's way)
# instead of DAgger.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin="$here/build/bin"
out="$here/runs/paper"
steps=3000000
imitation_steps=200000
seeds=5
episodes=100
actors=2
eval_seed=1000
report=""
suffix=""
dagger=true

while (($#)); do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --imitation-steps) imitation_steps=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --actors) actors=$2; shift 2 ;;
    --report) report=$2; shift 2 ;;
    --sb3) suffix="_sb3"; shift ;;
    --no-dagger) dagger=false; shift ;;
    -h|--help) sed -n '2,26p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "paper.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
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

# The config overrides of one model: <seed> [<heads> <expert checkpoint>].
overrides() {
  local seed=$1 heads=${2:-} expert=${3:-}
  local o=(--seed "$seed" --set "train.total_env_steps=$steps")
  if [ -n "$heads" ]; then
    # The two-stage training: imitation of the seed's trained baseline, then PPO. With the tuned
    # presets the imitation is DAgger (the student acts, the expert labels: docs/tuning.md
    # section 5); --sb3 keeps the first reproduction's expert-driven imitation.
    o+=(--set "model.attention_heads=$heads" --set "train.expert_checkpoint=$expert"
        --set "train.imitation_env_steps=$imitation_steps")
    [ -n "$suffix" ] || o+=(--set "train.dagger=$dagger")
  fi
  printf '%s\n' "${o[@]}"
}

# Trains one model with the service (learner + actors on this machine), resuming if interrupted:
# <name> <preset> <overrides...>. The run dir's config.pbtxt (the merged config) is kept as
# OUT/configs/<name>.pbtxt.
train() {
  local name=$1 preset=$2 dir="$out/$1"
  shift 2
  local have
  have=$(reached "$dir")
  if [ "$have" -ge "$steps" ]; then
    log "$name: trained ($have env steps), skipping"
  else
    local resume=()
    [ -f "$dir/checkpoints/latest.pb" ] && resume=(--resume)
    log "$name: training to $steps env steps ${resume[*]:+(resuming at $have)}"
    local t0 t1
    t0=$(date +%s)
    "$here/deploy/local/run.sh" --preset "$preset" "$@" --run-dir "$dir" --actors "$actors" --no-eval \
      "${resume[@]}" --port-base 5655 >>"$out/$name.train.log" 2>&1
    t1=$(date +%s)
    echo "$((t1 - t0))" >>"$dir/wall_seconds"
    log "$name: done in $((t1 - t0)) s"
  fi
  cp "$dir/config.pbtxt" "$out/configs/$name.pbtxt"
}

# --- Training --------------------------------------------------------------------------------
trained=()
for s in $(seq 0 $((seeds - 1))); do
  mapfile -t o < <(overrides "$s")
  train "baseline-s$s" "paper${suffix}_baseline" "${o[@]}"
  trained+=("baseline-s$s")
  for h in 1 2 4; do
    mapfile -t o < <(overrides "$s" "$h" "$out/baseline-s$s/checkpoints/latest.pb")
    train "attention$h-s$s" "paper$suffix" "${o[@]}"
    trained+=("attention$h-s$s")
  done
done

# --- Evaluation ------------------------------------------------------------------------------
# evaluate <name> <avdrl-evaluator run source args...>
evaluate() {
  local name=$1
  shift
  local dir="$out/eval/$name"
  if [ -f "$dir/summary.json" ]; then
    log "eval $name: done, skipping"
    return
  fi
  log "eval $name: $episodes episodes from seed $eval_seed"
  "$bin/avdrl-evaluator" run "$@" --episodes "$episodes" --seed "$eval_seed" --label "$name" \
    --out "$dir" --quiet >"$out/eval/$name.log" 2>&1
}
for m in "${trained[@]}"; do evaluate "$m" --checkpoint "$out/$m/checkpoints/latest.pb"; done
# The scripted IDM ego on the same episodes, in the models' simulator.
evaluate idm --policy idm --sim-config "$here/deploy/configs/paper_sim.pbtxt"

# The competence check: every model against the IDM ego on the same episodes (crash rate <= 0.05,
# off-road rate <= 0.01, mean return and mean distance at least the IDM ego's).
mean_of() {  # <episodes.csv> <column>: the column's mean
  awk -F, -v c="$2" 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == c) k = i; next } { s += $k; n++ }
    END { printf "%.6f", s / n }' "$1"
}
idm_return=$(mean_of "$out/eval/idm/episodes.csv" episode_return)
idm_distance=$(mean_of "$out/eval/idm/episodes.csv" distance_m)
{
  echo "model,episode_return,distance_m,crash_rate,offroad_rate,idm_return,idm_distance_m,competent"
  for m in "${trained[@]}"; do
    e="$out/eval/$m/episodes.csv"
    r=$(mean_of "$e" episode_return); d=$(mean_of "$e" distance_m)
    c=$(mean_of "$e" crashed); o=$(mean_of "$e" offroad)
    ok=$(awk -v r="$r" -v d="$d" -v c="$c" -v o="$o" -v ir="$idm_return" -v id="$idm_distance" \
      'BEGIN { print (c <= 0.05 && o <= 0.01 && r >= ir && d >= id) ? "yes" : "no" }')
    echo "$m,$r,$d,$c,$o,$idm_return,$idm_distance,$ok"
  done
} >"$out/competence.csv"
log "competence (IDM ego: return $idm_return, distance $idm_distance m): $(grep -c ',yes$' "$out/competence.csv") of ${#trained[@]} models"
column -s, -t <"$out/competence.csv" >&2 || true

# The study over seeds (the seed is the unit of evidence) and Figure 5 with a band over seeds.
if [ ! -f "$out/study/index.html" ] || [ "$out/competence.csv" -nt "$out/study/index.html" ]; then
  log "study: ${#trained[@]} models x seeds, statistics over seeds"
  study_runs=()
  for m in baseline attention1 attention2 attention4; do
    for s in $(seq 0 $((seeds - 1))); do study_runs+=("$out/eval/$m-s$s"); done
  done
  "$bin/avdrl-evaluator" study "${study_runs[@]}" --idm "$out/eval/idm" --runs-root "$out" --out "$out/study" \
    >"$out/study.md" 2>"$out/study.log"
fi
if [ ! -f "$out/curves/index.html" ] || [ "$out/competence.csv" -nt "$out/curves/index.html" ]; then
  log "curves: Figure 5, mean and band over seeds"
  "$bin/avdrl-evaluator" curves "${trained[@]/#/$out/}" --out "$out/curves" >"$out/curves.log" 2>&1
fi
# Figures 9 and 10 of the 2-head model on every seed, heads 1 and 2 (which head attends to what
# differs between seeds: docs/reproduction.md).
if "$bin/avdrl-evaluator" causal --help >/dev/null 2>&1; then
  for s in $(seq 0 $((seeds - 1))); do
    for h in 1 2; do
      d="$out/causal_seeds/s$s-h$h"
      [ -f "$d/done" ] && continue
      log "causal: attention2-s$s, head $h"
      mkdir -p "$d"
      "$bin/avdrl-evaluator" causal --trace "$out/eval/attention2-s$s" --head "$h" --out "$d" \
        >"$d.log" 2>&1 && touch "$d/done"
    done
  done
fi

# Figure 6 and the analyses: the seed-0 models, with the IDM ego beside them.
models=(baseline-s0 attention1-s0 attention2-s0 attention4-s0)
if [ ! -f "$out/compare/index.html" ]; then
  log "compare: Figure 6"
  "$bin/avdrl-evaluator" compare "${models[@]/#/$out/eval/}" "$out/eval/idm" --labels "$(IFS=,; echo "${models[*]}"),idm" \
    --out "$out/compare" >"$out/compare.log" 2>&1
fi
if [ ! -f "$out/causal/done" ] && "$bin/avdrl-evaluator" causal --help >/dev/null 2>&1; then
  log "causal: ICD / TS-ICD on the 2-head model's attention (Figures 9, 10)"
  "$bin/avdrl-evaluator" causal --trace "$out/eval/attention2-s0" --out "$out/causal" \
    >"$out/causal.log" 2>&1 && touch "$out/causal/done"
fi
# The paper analyses head 1; head 2 (which attends to the ego) as a sensitivity check.
if [ ! -f "$out/causal_head2/done" ] && "$bin/avdrl-evaluator" causal --help >/dev/null 2>&1; then
  log "causal: the same on head 2"
  "$bin/avdrl-evaluator" causal --trace "$out/eval/attention2-s0" --head 2 --out "$out/causal_head2" \
    >"$out/causal_head2.log" 2>&1 && touch "$out/causal_head2/done"
fi

# The ICD edges at the ego tested by intervention in the simulator (docs/causal.md, "Interventions"):
# into the 2-head model's evaluation folder, so that its report links the result.
if [ ! -f "$out/intervene/done" ] && "$bin/avdrl-evaluator" intervene --help >/dev/null 2>&1; then
  log "intervene: branch before every lane change of the 2-head model and judge the ICD edges"
  mkdir -p "$out/intervene"
  "$bin/avdrl-evaluator" intervene --checkpoint "$out/attention2-s0/checkpoints/latest.pb" \
    --trace "$out/eval/attention2-s0" --out "$out/eval/attention2-s0/intervene" --quiet \
    >"$out/intervene.log" 2>&1 && touch "$out/intervene/done"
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
ex="$out/eval/attention2-s0/explain"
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
if [ -d "$out/eval/attention2-s0/intervene" ]; then
  rm -rf "$report/interventions"
  cp -r "$out/eval/attention2-s0/intervene" "$report/interventions"
fi
cp "$out/competence.csv" "$report/competence.csv"
if [ -d "$out/study" ]; then
  for f in seed_means.csv seed_stats.csv seed_differences.csv training_return.csv training_differences.csv \
           fig6_seeds.png fig6_seeds_episodes.csv \
           fig6_seeds_means.csv; do
    [ -f "$out/study/$f" ] && cp "$out/study/$f" "$report/figures/$f"
  done
fi
[ -d "$out/curves/figures" ] && cp "$out"/curves/figures/*.png "$report/figures/" 2>/dev/null || true
for s in $(seq 0 $((seeds - 1))); do
  cp "$out/eval/attention2-s$s/explain/head_summary.csv" "$report/figures/attention2-s${s}_head_summary.csv" 2>/dev/null || true
  for h in 1 2; do
    d="$out/causal_seeds/s$s-h$h"
    [ -f "$d/causal_edges.csv" ] && cp "$d/causal_edges.csv" "$report/figures/causal_attention2-s$s-h${h}_edges.csv"
    [ -f "$d/causal_summary.csv" ] && cp "$d/causal_summary.csv" "$report/figures/causal_attention2-s$s-h${h}_summary.csv"
  done
done
# The report's configs name the expert as the report's own baseline checkpoint (relative to the
# repository root when the report is inside it), so that a config can be trained again from the
# report alone; the run dirs keep the path the run used.
report_ref=$(cd "$report" && pwd)
case "$report_ref" in "$here"/*) report_ref=${report_ref#"$here"/} ;; esac
for m in "${trained[@]}"; do
  cp "$out/$m/checkpoints/latest.pb" "$report/checkpoints/$m.pb"
  seed=${m##*-s}
  sed "s|^\( *expert_checkpoint: \).*\$|\1\"$report_ref/checkpoints/baseline-s$seed.pb\"|" \
    "$out/configs/$m.pbtxt" >"$report/configs/$m.pbtxt"
done
python3 "$here/deploy/experiments/paper_numbers.py" --seeds "$seeds" "$out" "${models[@]}" >"$report/numbers.md"

log "all done: $out (figures in $out/figures, comparison in $out/compare, evaluations in $out/eval)"
