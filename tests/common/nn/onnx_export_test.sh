#!/usr/bin/env bash
# avdrl-model export --format onnx on the seed-0 checkpoints of the four models in
# docs/reproduction/checkpoints (baseline, 1-, 2- and 4-head attention): the ONNX checker (python3-onnx, full check with shape inference)
# accepts each, and ONNX Runtime (onnxruntime-node, installed by scripts/test.sh) gives the outputs
# of `avdrl-model forward` on simulator observations within float32 rounding (2e-5 of 1 + |value|).
# Exit 77 (skipped) without node, the runtime package or python3's onnx.
#   onnx_export_test.sh AVDRL_SIM AVDRL_MODEL SOURCE_DIR NPM_PREFIX WORK_DIR
set -euo pipefail
SIM=$1 MODEL=$2 SRC=$3 NPM=$4 W=$5
fail() { echo "FAIL: $*" >&2; exit 1; }
skip() { echo "onnx_export_test: $*: skipped"; exit 77; }
PY=/usr/bin/python3
[ -x "$PY" ] && "$PY" -c "import onnx" 2>/dev/null || skip "no python3-onnx"
command -v node > /dev/null || skip "no node"
[ -d "$NPM/node_modules/onnxruntime-node" ] || skip "no onnxruntime-node in $NPM (scripts/test.sh installs it)"
rm -rf "$W" && mkdir -p "$W"
for m in baseline attention1 attention2 attention4; do
  ckpt="$SRC/docs/reproduction/checkpoints/$m-s0.pb"
  "$MODEL" export "$ckpt" --format onnx --out "$W/$m.onnx" 2> "$W/$m.export.log" || fail "export $m: $(cat "$W/$m.export.log")"
  "$PY" -c "import onnx, sys; onnx.checker.check_model(onnx.load(sys.argv[1]), full_check=True)" "$W/$m.onnx" \
    || fail "the ONNX checker refuses $m"
  # Simulator observations: three episodes driven by the model itself.
  "$SIM" rollout --checkpoint "$ckpt" --episodes 3 --seed 21 --obs-out "$W/$m.obs.csv" > /dev/null 2>&1 || fail "rollout $m"
  "$MODEL" forward "$ckpt" --obs "$W/$m.obs.csv" --out "$W/$m.ref.csv" 2> /dev/null || fail "forward $m"
  heads=0
  case $m in attention*) heads=${m#attention} ;; esac
  echo "== $m"
  NODE_PATH="$NPM/node_modules" node "$SRC/tests/common/nn/onnx_runtime_check.js" "$W/$m.onnx" "$W/$m.obs.csv" \
    "$W/$m.ref.csv" "$heads" 2e-5 || fail "ONNX Runtime's outputs differ from avdrl-model forward for $m"
done
# A file that is not a checkpoint is an error naming it.
set +e; out=$("$MODEL" export "$W/baseline.obs.csv" --format onnx --out "$W/x.onnx" 2>&1); rc=$?; set -e
[ "$rc" -ne 0 ] || fail "exporting a CSV succeeded"
echo "onnx_export_test: all checks passed"
