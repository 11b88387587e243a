"""Writes random causal-discovery cases and causality-lab's answers for them (reference_cases*.txt).

Usage: CAUSALITY_LAB=/path/to/causality-lab python3 make_reference_cases.py OUT SEED \
           N_ORACLE N_DATA N_ATTENTION N_TS
Needs numpy and scipy (Debian: python3-numpy python3-scipy). See README.md for the TS-ICD patch.

Environment:
  SIZE=small (default)  4-8 nodes; TS windows of up to 8 nodes.
  SIZE=large            9-25 nodes: DAGs with up to 3 latents, ICD on simulated data and on
                        CLEANN attention of 9-25 rows, TS-ICD mostly with window 3 over 7 variables.
  COMPACT=1             store the correlation matrix the reference used instead of the attention
                        matrix (icd_corr, CORR) or the series (tsicd_corr: the unrolled window's
                        Pearson correlation and its sample count), which keeps large cases small;
  KEEP_RAW=K            with COMPACT=1, still store the first K attention and K TS cases raw.
  CASE_TIMEOUT=S        skip (and name on stderr) a case on which the reference needs more than S
                        seconds of CPU time; the random draws of later cases do not change.

The script re-runs itself with PYTHONHASHSEED=0: causality-lab keeps its three edge-mark names in
a Python set of strings, whose order (and so the order in which a node's neighbours are collected)
follows the per-process string hash seed. Seed 0 makes the reference's answer well defined.
"""
import sys, random, os, signal
if os.environ.get('PYTHONHASHSEED') != '0':
    os.execve(sys.executable, [sys.executable] + sys.argv, dict(os.environ, PYTHONHASHSEED='0'))
SIZE = os.environ.get('SIZE', 'small')
assert SIZE in ('small', 'large'), 'SIZE is small or large'
LARGE = SIZE == 'large'
COMPACT = os.environ.get('COMPACT') == '1'
KEEP_RAW = int(os.environ.get('KEEP_RAW', '0'))
if 'CAUSALITY_LAB' not in os.environ:
    sys.exit('set CAUSALITY_LAB to a checkout of IntelLabs/causality-lab')
sys.path.insert(0, os.environ['CAUSALITY_LAB'])
import numpy as np
from graphical_models import DAG
from causal_discovery_utils.cond_indep_tests import DSep, CondIndepParCorr
from causal_discovery_utils.data_utils import unroll_temporal_data
from causal_discovery_utils.stat_utils import cov_to_corr
from causal_discovery_algs import LearnStructICD
from causal_discovery_algs.ts_icd import LearnStructTSICD

def fmt(x): return repr(float(x))

CASE_TIMEOUT = int(os.environ.get('CASE_TIMEOUT', '0'))

class CaseTimeout(Exception): pass

def _on_alarm(signum, frame): raise CaseTimeout()

def learn(name, learner):
    """Runs the learner; False (case skipped) when it needs more than CASE_TIMEOUT s of CPU."""
    if CASE_TIMEOUT <= 0:
        learner.learn_structure()
        return True
    signal.signal(signal.SIGPROF, _on_alarm)
    signal.setitimer(signal.ITIMER_PROF, CASE_TIMEOUT)  # CPU time, whatever else runs
    try:
        learner.learn_structure()
        return True
    except CaseTimeout:
        sys.stderr.write(f'{name}: skipped after {CASE_TIMEOUT} s\n')
        return False
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)

def random_dag(rng, n_total, p_edge):
    order = list(range(n_total)); rng.shuffle(order)
    edges = []
    for a in range(n_total):
        for b in range(a + 1, n_total):
            if rng.random() < p_edge:
                edges.append((order[a], order[b]))
    return edges

def relabel_latents(rng, n_total, edges, n_latent):
    # pick latents among nodes with >= 2 children, relabel so observed = 0..k-1
    children = {v: [c for (p, c) in edges if p == v] for v in range(n_total)}
    cands = [v for v in range(n_total) if len(children[v]) >= 2]
    rng.shuffle(cands)
    lat = cands[:n_latent]
    obs = [v for v in range(n_total) if v not in lat]
    rng.shuffle(obs)
    new = {v: i for i, v in enumerate(obs)}
    for j, v in enumerate(lat): new[v] = len(obs) + j
    return [(new[p], new[c]) for (p, c) in edges], len(obs)

def simulate(rng_np, n_total, edges, n):
    order = topo(n_total, edges)
    X = np.zeros((n, n_total))
    for v in order:
        x = rng_np.normal(size=n)
        for (p, c) in edges:
            if c == v:
                w = rng_np.uniform(0.5, 1.5) * rng_np.choice([-1, 1])
                x = x + w * X[:, p]
        X[:, v] = x
    return X

def topo(n, edges):
    indeg = [0]*n
    for p, c in edges: indeg[c] += 1
    out = []; ready = [v for v in range(n) if indeg[v] == 0]
    while ready:
        v = ready.pop(0); out.append(v)
        for p, c in edges:
            if p == v:
                indeg[c] -= 1
                if indeg[c] == 0: ready.append(c)
    return out

def make_dag(n_total, edges):
    dag = DAG(set(range(n_total)))
    for p, c in edges: dag.add_edges({p}, c)
    return dag

def emit(f, name, kind, header, matrix_lines, counts, adj):
    f.write(f'CASE {name}\nKIND {kind}\n')
    for h in header: f.write(h + '\n')
    for line in matrix_lines: f.write(line + '\n')
    f.write('COUNTS ' + ' '.join(str(c) for c in counts) + '\n')
    f.write('PAG\n')
    for row in adj: f.write(' '.join(str(int(v)) for v in row) + '\n')
    f.write('END\n')
    f.flush()

def graph_size(rng, max_latents):
    # Observed nodes, latents and the edge probability of the random DAG.
    if LARGE:
        n_obs = rng.randint(9, 25); n_lat = rng.randint(0, max_latents)
        n_total = n_obs + n_lat
        return n_obs, n_lat, rng.uniform(1.5, 4.0) / (n_total - 1)  # mean degree 1.5-4
    n_obs = rng.randint(4, 8); n_lat = rng.randint(0, max_latents)
    return n_obs, n_lat, rng.uniform(0.2, 0.5)

def main(out_path, seed, n_oracle, n_data, n_attention, n_ts):
    rng = random.Random(seed); rng_np = np.random.default_rng(seed)
    with open(out_path, 'w') as f:
        for c in range(n_oracle):
            n_obs, n_lat, p_edge = graph_size(rng, 3)
            n_total = n_obs + n_lat
            edges = random_dag(rng, n_total, p_edge)
            edges, k = relabel_latents(rng, n_total, edges, n_lat)
            dag = make_dag(n_total, edges)
            ci = DSep(dag, count_tests=True, use_cache=True)
            sel = rng.random() < 0.7
            icd = LearnStructICD(set(range(k)), ci, is_selection_bias=sel)
            if not learn(f'oracle{c}', icd): continue
            emit(f, f'oracle{c}', 'icd_oracle',
                 [f'NODES {k}', f'SELECTION {int(sel)}', f'DAG {n_total} ' + ' '.join(f'{p} {q}' for p, q in edges)],
                 [], ci.test_counter, icd.graph.get_adj_mat())
        for c in range(n_data):
            n_obs, n_lat, p_edge = graph_size(rng, 2)
            n_total = n_obs + n_lat
            edges = random_dag(rng, n_total, p_edge)
            edges, k = relabel_latents(rng, n_total, edges, n_lat)
            n = rng.choice([200, 500, 1000, 3000])
            X = simulate(rng_np, n_total, edges, n)[:, :k]
            alpha = rng.choice([0.01, 0.05, 0.001])
            ci = CondIndepParCorr(threshold=alpha, dataset=X, count_tests=True, use_cache=True)
            R = ci.correlation_matrix
            icd = LearnStructICD(set(range(k)), ci)
            if not learn(f'data{c}', icd): continue
            emit(f, f'data{c}', 'icd_corr', [f'NODES {k}', f'N {n}', f'ALPHA {fmt(alpha)}', 'CORR'],
                 [' '.join(fmt(v) for v in row) for row in R], ci.test_counter, icd.graph.get_adj_mat())
        for c in range(n_attention):
            if LARGE:
                T = rng.choice([50, 100, 200]); k = rng.randint(9, 25)
            else:
                T = rng.choice([20, 50, 100]); k = 7
            logits = rng_np.normal(size=(k, T)) * rng.uniform(0.5, 3.0)
            # mix a few rows so that there is structure
            for i in range(1, k):
                if rng.random() < 0.6:
                    j = rng.randrange(i)
                    logits[i] += rng.uniform(0.5, 2.0) * logits[j]
            A = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
            A = np.vectorize(lambda v: float(f'{v:.12g}'))(A)
            R = cov_to_corr(np.matmul(A, A.transpose()))
            n = rng.choice([64, 128, 768])
            alpha = rng.choice([0.01, 0.05])
            ci = CondIndepParCorr(threshold=alpha, dataset=None, num_records=n, num_vars=k,
                                  count_tests=True, use_cache=True)
            ci.correlation_matrix = R
            icd = LearnStructICD(set(range(k)), ci)
            if not learn(f'attention{c}', icd): continue
            if COMPACT and c >= KEEP_RAW:
                header, lines = 'CORR', [' '.join(fmt(v) for v in row) for row in R]
            else:
                header, lines = 'ATTENTION ' + str(T), [' '.join(fmt(v) for v in row) for row in A]
            emit(f, f'attention{c}', 'icd_corr', [f'NODES {k}', f'N {n}', f'ALPHA {fmt(alpha)}', header],
                 lines, ci.test_counter, icd.graph.get_adj_mat())
        for c in range(n_ts):
            if LARGE:
                d, w = (7, 3) if rng.random() < 0.5 else rng.choice(
                    [(3, 3), (4, 3), (5, 3), (6, 3), (8, 3), (5, 4), (6, 4), (9, 2), (12, 2)])
            else:
                d, w = rng.choice([(2, 2), (2, 3), (3, 2), (4, 2), (2, 4)])
            steps = rng.choice([400, 1000])
            # SVAR(1) with contemporaneous effects among variables in index order
            X = np.zeros((steps + 50, d))
            B0 = np.zeros((d, d)); B1 = np.zeros((d, d))
            for i in range(d):
                B1[i, i] = rng.uniform(0.3, 0.7)
                for j in range(d):
                    if j != i and rng.random() < 0.3: B1[i, j] = rng.uniform(0.3, 0.6) * rng.choice([-1, 1])
                    if j < i and rng.random() < 0.4: B0[i, j] = rng.uniform(0.4, 0.8) * rng.choice([-1, 1])
            M = np.linalg.inv(np.eye(d) - B0) @ B1
            radius = np.abs(np.linalg.eigvals(M)).max()
            if radius > 0.8: B1 *= 0.8 / radius
            for t in range(1, steps + 50):
                for i in range(d):
                    X[t, i] = B1[i] @ X[t - 1] + B0[i, :i] @ X[t, :i] + rng_np.normal()
            X = np.vectorize(lambda v: float(f'{v:.10g}'))(X[50:])
            alpha = rng.choice([0.01, 0.001])
            unrolled, _, nodes_list = unroll_temporal_data(X, list(range(d)), w, reverse_temporal_order=True)
            ci = CondIndepParCorr(threshold=alpha, dataset=unrolled, count_tests=True, use_cache=True)
            ts = LearnStructTSICD(nodes_list, ci)
            if not learn(f'ts{c}', ts): continue
            if COMPACT and c >= KEEP_RAW:
                emit(f, f'ts{c}', 'tsicd_corr',
                     [f'VARS {d}', f'WINDOW {w}', f'N {unrolled.shape[0]}', f'ALPHA {fmt(alpha)}', 'CORR'],
                     [' '.join(fmt(v) for v in row) for row in ci.correlation_matrix],
                     ci.test_counter, ts.graph.get_adj_mat())
            else:
                emit(f, f'ts{c}', 'tsicd_series',
                     [f'VARS {d}', f'WINDOW {w}', f'ALPHA {fmt(alpha)}', f'SERIES {steps}'],
                     [' '.join(fmt(v) for v in row) for row in X], ci.test_counter, ts.graph.get_adj_mat())

if __name__ == '__main__':
    main(sys.argv[1], int(sys.argv[2]), *[int(a) for a in sys.argv[3:7]])
