// Runs an ONNX model exported by `avdrl-model export --format onnx` in ONNX Runtime (the
// onnxruntime-node package's CPU build) on an observation CSV (columns o0..o34) and compares every
// output with `avdrl-model forward`'s CSV of the same rows. Prints the largest differences; exits 1
// when one exceeds TOL * (1 + |reference|).
//   node onnx_runtime_check.js MODEL.onnx OBS.csv FORWARD.csv HEADS TOL
"use strict";
const fs = require("fs");
const ort = require("onnxruntime-node");

function readCsv(path) {
  const lines = fs.readFileSync(path, "utf8").trim().split("\n");
  const header = lines[0].split(",");
  return { header, rows: lines.slice(1).map(l => l.split(",").map(Number)) };
}

async function main() {
  const [modelPath, obsPath, refPath, headsText, tolText] = process.argv.slice(2);
  const heads = parseInt(headsText, 10), tol = parseFloat(tolText);
  const obs = readCsv(obsPath), ref = readCsv(refPath);
  const cols = Array.from({ length: 35 }, (_, k) => obs.header.indexOf("o" + k));
  if (cols.some(c => c < 0)) throw new Error("the observation CSV lacks o0..o34");
  const n = obs.rows.length;
  if (ref.rows.length !== n) throw new Error(`${n} observations but ${ref.rows.length} reference rows`);
  const data = new Float32Array(n * 35);
  obs.rows.forEach((r, i) => cols.forEach((c, k) => { data[35 * i + k] = r[c]; }));
  const session = await ort.InferenceSession.create(modelPath);
  const out = await session.run({ obs: new ort.Tensor("float32", data, [n, 7, 5]) });
  const expect = { mean: [2, ["mean_throttle", "mean_steering"]], log_std: [2, ["log_std_throttle", "log_std_steering"]],
                   value: [1, ["value"]] };
  if (heads > 0) {
    const names = [];
    const slots = ["ego", "leader", "follower", "left_leader", "left_follower", "right_leader", "right_follower"];
    for (let h = 1; h <= heads; h++) for (const s of slots) names.push(`attn_h${h}_${s}`);
    expect.attention = [7 * heads, names];
  }
  let worst = 0, failed = false;
  for (const [name, [width, columns]] of Object.entries(expect)) {
    const t = out[name];
    if (!t) throw new Error(`the model has no output '${name}'`);
    if (t.data.length !== n * width) throw new Error(`output '${name}' has ${t.data.length} numbers, want ${n * width}`);
    let maxAbs = 0, maxRel = 0;
    columns.forEach((column, k) => {
      const c = ref.header.indexOf(column);
      if (c < 0) throw new Error(`the reference lacks column ${column}`);
      for (let i = 0; i < n; i++) {
        const r = ref.rows[i][c], d = Math.abs(t.data[width * i + k] - r), rel = d / (1 + Math.abs(r));
        maxAbs = Math.max(maxAbs, d); maxRel = Math.max(maxRel, rel);
        if (!(rel <= tol)) failed = true;
      }
    });
    worst = Math.max(worst, maxRel);
    console.log(`${name}: ${n} x ${width}, max |diff| ${maxAbs.toExponential(2)}, max |diff| / (1 + |ref|) ${maxRel.toExponential(2)}`);
  }
  console.log(`worst ${worst.toExponential(2)} (tolerance ${tol})`);
  process.exit(failed ? 1 : 0);
}
main().catch(e => { console.error("onnx_runtime_check: " + e.message); process.exit(2); });
