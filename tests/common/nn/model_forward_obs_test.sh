#!/usr/bin/env bash
# avdrl-model forward on what avdrl-sim replay --obs-out writes: its ttc_s column is inf whenever
# the ego does not close in on a leader, which must not stop the forward pass; a non-finite
# observation column must, naming the row and column.
# Usage: model_forward_obs_test.sh AVDRL_SIM AVDRL_MODEL SOURCE_DIR WORK_DIR
set -euo pipefail
SIM=$1 MODEL=$2 SRC=$3 T=$4
rm -rf "$T" && mkdir -p "$T"
fail() { echo "FAIL: $*" >&2; exit 1; }
scene="$SRC/tests/data/highway_env/scene01"
"$SIM" replay --scenario "$scene/scenario.pbtxt" --actions "$scene/actions.csv" --out "$T/states.csv" \
  --obs-out "$T/obs.csv"
printf 'model { architecture: ARCH_EGO_ATTENTION attention_heads: 2 }\n' > "$T/run.pbtxt"
"$MODEL" init --config "$T/run.pbtxt" --seed 1 --out "$T/m.pb"
ttc=$(head -1 "$T/obs.csv" | tr ',' '\n' | grep -n '^ttc_s$' | cut -d: -f1)
[ -n "$ttc" ] || fail "obs.csv has no ttc_s column"
grep -qx inf <<<"$(cut -d, -f"$ttc" "$T/obs.csv")" || fail "the scene has no step with ttc_s = inf: pick another"
"$MODEL" forward "$T/m.pb" --obs "$T/obs.csv" --out "$T/out.csv" || fail "forward refused replay output"
[ "$(wc -l < "$T/out.csv")" -eq "$(wc -l < "$T/obs.csv")" ] || fail "forward: one output row per observation row"
header=$(head -1 "$T/out.csv")
grep -q "attn_h1_ego" <<<"$header" || fail "forward: no attention columns"
# Heads are numbered 1..H (as in the paper, trace.csv and causal --head): h1 and h2 for 2 heads.
attn=$(echo "$header" | tr ',' '\n' | sed -n 's/^\(attn_h[0-9]*\)_.*/\1/p' | sort -u | tr '\n' ' ')
[ "$attn" = "attn_h1 attn_h2 " ] || fail "forward: attention heads are '$attn', expected 'attn_h1 attn_h2 '"
echo "$header" | tr ',' '\n' | grep -c '^attn_h' | grep -qx 14 || fail "forward: not 2 x 7 attention columns: $header"
# o3 is the ego's vx: make it inf in the first data row.
o3=$(head -1 "$T/obs.csv" | tr ',' '\n' | grep -n '^o3$' | cut -d: -f1)
awk -F, -v OFS=, -v c="$o3" 'NR == 2 { $c = "inf" } { print }' "$T/obs.csv" > "$T/bad.csv"
set +e
msg=$("$MODEL" forward "$T/m.pb" --obs "$T/bad.csv" --out "$T/bad_out.csv" 2>&1)
rc=$?
set -e
[ "$rc" -eq 1 ] || fail "forward on a non-finite observation: exit $rc, expected 1"
grep -q "data row 1 column 'o3'" <<<"$msg" || fail "forward's error does not name the cell: $msg"
echo "model_forward_obs_test: ok"
