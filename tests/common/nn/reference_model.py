#!/usr/bin/env python3
"""An independent rebuild of avdrl's policy networks from docs/model.md, in plain Python (float64).

For the baseline and the 1-, 2- and 4-head ego-attention models: trains a checkpoint for two updates
with avdrl-train (so that biases are non-zero), exports it with `avdrl-model export`, runs
`avdrl-model forward` on random observations (absent rows filled with garbage, one row with every
slot absent) and compares every output with this file's forward pass. Exits non-zero on a mismatch.

Usage: reference_model.py --avdrl-train BIN --avdrl-model BIN --source-dir DIR --work-dir DIR
"""

import argparse
import csv
import json
import math
import os
import random
import shutil
import subprocess
import sys

ROWS, COLS = 7, 5
SLOTS = ["ego", "leader", "follower", "left_leader", "left_follower", "right_leader",
         "right_follower"]
TOLERANCE = 1e-4  # |avdrl - reference| <= TOLERANCE * (1 + |reference|)
OBS_ROWS = 24


class Model:
    """The tensors of docs/model.md section 3, read from `avdrl-model export` JSON."""

    def __init__(self, path):
        with open(path) as f:
            data = json.load(f)
        self.spec = data["spec"]
        params = data["parameters"]
        self.tensors = {}
        for t in self.spec["tensors"]:
            shape = [int(s) for s in t["shape"]]
            offset = int(t["offset"])
            if len(shape) == 2:  # [in, out], row-major
                n_in, n_out = shape
                self.tensors[t["name"]] = [params[offset + i * n_out: offset + (i + 1) * n_out]
                                           for i in range(n_in)]
            else:
                self.tensors[t["name"]] = params[offset: offset + shape[0]]

    def dense(self, x, name, bias=True):
        """y = x W + b with W of shape [in, out]."""
        w = self.tensors[name + ".weight"]
        n_out = len(w[0])
        y = list(self.tensors[name + ".bias"]) if bias else [0.0] * n_out
        for i, xi in enumerate(x):
            if xi == 0.0:
                continue
            row = w[i]
            for o in range(n_out):
                y[o] += xi * row[o]
        return y

    def mlp2(self, x, name):
        relu = lambda v: [max(a, 0.0) for a in v]
        return relu(self.dense(relu(self.dense(x, name + ".0")), name + ".1"))

    def head(self, features, name):
        h = features
        for layer in range(int(self.spec["head_hidden_layers"])):
            h = [math.tanh(a) for a in self.dense(h, "%s.%d" % (name, layer))]
        return self.dense(h, name + ".out")

    def forward(self, obs):
        """obs: the 35 numbers. Returns (mean[2], log_std[2], value, attention[H*7])."""
        attention = []
        if self.spec["architecture"] == "ARCH_MLP":
            features = self.mlp2(obs, "extractor")
        else:
            rows = [obs[COLS * j: COLS * (j + 1)] for j in range(ROWS)]
            present = [not (r[0] < 0.5) for r in rows]
            e = [self.mlp2(rows[0], "ego_embedding")]
            e += [self.mlp2(rows[j], "others_embedding") for j in range(1, ROWS)]
            q = self.dense(e[0], "attention.query", bias=False)
            k = [self.dense(ej, "attention.key", bias=False) for ej in e]
            v = [self.dense(ej, "attention.value", bias=False) for ej in e]
            heads = int(self.spec["attention_heads"])
            d = int(self.spec["feature_size"])
            dh = d // heads
            out = []
            for h in range(heads):
                lo, hi = h * dh, (h + 1) * dh
                if any(present):
                    s = [sum(q[c] * k[j][c] for c in range(lo, hi)) / math.sqrt(dh)
                         for j in range(ROWS)]
                    m = max(s[j] for j in range(ROWS) if present[j])
                    ex = [math.exp(s[j] - m) if present[j] else 0.0 for j in range(ROWS)]
                    total = sum(ex)
                    p = [x / total for x in ex]
                else:  # every row absent: rl-agents' -1e9 fill gives uniform weights
                    p = [1.0 / ROWS] * ROWS
                attention += p
                out += [sum(p[j] * v[j][c] for j in range(ROWS)) for c in range(lo, hi)]
            combined = self.dense(out, "attention.combine", bias=False)
            features = [(a + b) / 2 for a, b in zip(combined, e[0])]
        mean = self.head(features, "policy")
        value = self.head(features, "value")[0]
        return mean, list(self.tensors["log_std"]), value, attention


def random_observations(rng, n):
    rows = []
    for b in range(n):
        obs = [0.0] * (ROWS * COLS)
        for j in range(ROWS):
            present = (j == 0 or rng.random() < 0.6) and b != n - 1
            garbage = not present and rng.random() < 0.5
            if present or garbage:
                obs[COLS * j] = 1.0 if present else rng.uniform(-1, 0.49)
                for c in range(1, COLS):
                    obs[COLS * j + c] = rng.uniform(-1, 1) if present else rng.uniform(-9, 9)
        rows.append(obs)
    return rows


MODELS = {
    "baseline": "architecture: ARCH_MLP",
    "attention1": "architecture: ARCH_EGO_ATTENTION attention_heads: 1",
    "attention2": "architecture: ARCH_EGO_ATTENTION attention_heads: 2",
    "attention4": "architecture: ARCH_EGO_ATTENTION attention_heads: 4",
}


def compare(name, ckpt, work, rng, args, require_biases=True):
    """Runs avdrl-model on random observations of `ckpt` and compares with this file's forward.
    Returns the number of mismatches; prints the largest relative and absolute differences."""
    failures = 0
    model_json = os.path.join(work, "model.json")
    subprocess.run([args.avdrl_model, "export", ckpt, "--out", model_json], check=True)
    observations = random_observations(rng, OBS_ROWS)
    obs_csv = os.path.join(work, "obs.csv")
    with open(obs_csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step"] + ["o%d" % k for k in range(ROWS * COLS)] + ["reward"])
        for b, obs in enumerate(observations):
            w.writerow([b] + [repr(x) for x in obs] + [0])
    out_csv = os.path.join(work, "out.csv")
    subprocess.run([args.avdrl_model, "forward", ckpt, "--obs", obs_csv, "--out", out_csv],
                   check=True)
    m = Model(model_json)
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    worst = 0.0
    worst_abs = 0.0
    biases = sum(abs(x) for t in m.spec["tensors"] if t["role"] == "ROLE_BIAS"
                 for x in m.tensors[t["name"]])
    for b, obs in enumerate(observations):
        mean, log_std, value, attention = m.forward(obs)
        expected = {"mean_throttle": mean[0], "mean_steering": mean[1],
                    "log_std_throttle": log_std[0], "log_std_steering": log_std[1],
                    "value": value}
        for h in range(len(attention) // ROWS):
            for j in range(ROWS):
                # Heads are numbered 1..H in the columns (as in the paper and trace.csv).
                expected["attn_h%d_%s" % (h + 1, SLOTS[j])] = attention[h * ROWS + j]
        if set(expected) | {"row", "step"} != set(rows[b]):
            print("%s: columns differ: %s" % (name, sorted(set(rows[b]) ^ set(expected))))
            failures += 1
            break
        for column, ref in expected.items():
            got = float(rows[b][column])
            err = abs(got - ref) / (1 + abs(ref))
            worst = max(worst, err)
            worst_abs = max(worst_abs, abs(got - ref))
            if err > TOLERANCE:
                print("%s: row %d %s: avdrl %.9g, reference %.9g" % (name, b, column, got, ref))
                failures += 1
    print("%s: %d rows, %d outputs each, largest relative difference %.2e, absolute %.2e (bias mass %.3g)"
          % (name, len(observations), len(expected), worst, worst_abs, biases))
    if require_biases and biases == 0:
        print("%s: the trained checkpoint has zero biases" % name)
        failures += 1
    return failures


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--avdrl-train")
    ap.add_argument("--avdrl-model", required=True)
    ap.add_argument("--source-dir", required=True)
    ap.add_argument("--work-dir", required=True)
    ap.add_argument("--checkpoints", nargs="*", default=[],
                    help="compare on these checkpoint files instead of training fresh ones")
    args = ap.parse_args()
    shutil.rmtree(args.work_dir, ignore_errors=True)
    os.makedirs(args.work_dir)
    if args.checkpoints:
        rng = random.Random(7)
        failures = 0
        for ckpt in args.checkpoints:
            name = os.path.basename(ckpt)
            work = os.path.join(args.work_dir, name)
            os.makedirs(work)
            failures += compare(name, ckpt, work, rng, args)
        print("FAILED: %d mismatches" % failures if failures else "OK")
        return 1 if failures else 0
    if not args.avdrl_train:
        ap.error("--avdrl-train is needed unless --checkpoints is given")
    with open(os.path.join(args.source_dir, "deploy/configs/paper_sim.pbtxt")) as f:
        sim = f.read()
    rng = random.Random(7)
    failures = 0
    for name, model in MODELS.items():
        work = os.path.join(args.work_dir, name)
        os.makedirs(work)
        config = os.path.join(work, "config.pbtxt")
        with open(config, "w") as f:
            f.write("sim {\n%s\n}\nmodel { %s }\n" % (sim, model))
            f.write("train { seed: 1 num_envs: 2 steps_per_env: 64 total_env_steps: 256 }\n")
            f.write("ppo { num_epochs: 2 }\n")
        run = os.path.join(work, "run")
        subprocess.run([args.avdrl_train, "--config", config, "--run-dir", run], check=True,
                       stdout=subprocess.DEVNULL)
        ckpt = os.path.join(run, "checkpoints", "latest.pb")
        failures += compare(name, ckpt, work, rng, args)
    if failures:
        print("FAILED: %d mismatches" % failures)
        return 1
    print("OK: avdrl's outputs match the reference written from docs/model.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
