"""Writes random PAGs, one orientation step of causality-lab on each, and the result (rule_cases.txt):
the marks and the iteration order of every per-node mark set, for checking that our rules write the
same marks in the same order as the reference (the order decides later set orders).

Usage: CAUSALITY_LAB=/path/to/causality-lab python3 make_rule_cases.py OUT SEED N_CASES
Re-runs itself with PYTHONHASHSEED=0 (see make_reference_cases.py).

Format, one case per CASE ... END block:
  NODES n                          Pag::Complete(n, circle)
  OPS op...                        d i j: delete_edge(i, j); m i j k: replace_edge_mark(i, j, mark
                                   code k) (the mark at j); s i j z...: set_sepset(i, j, (z...))
                                   (ops separated by ';')
  STEP name                        r0, r1..r10 (one call), reset, or fix1234 / fix567 / fix8910
                                   (maximally_orient_pattern with those rules)
  MODIFIED 0|1                     the rule's return value (1 for the others)
  PAG                              then n rows of the adjacency matrix after the step
  SETS                             then n rows: list(_graph[v][m]) for m = circle, arrowhead, tail,
                                   separated by '|'
  ADJ                              then one row: for every v, list(find_adjacent_nodes(v)), '|'-separated
"""
import os, random, sys
if os.environ.get('PYTHONHASHSEED') != '0':
    os.execve(sys.executable, [sys.executable] + sys.argv, dict(os.environ, PYTHONHASHSEED='0'))
sys.path.insert(0, os.environ['CAUSALITY_LAB'])
from graphical_models import PAG, arrow_head_types as Mark
from causal_discovery_utils.constraint_based import SeparationSet

CODE = {Mark.Circle: 1, Mark.Directed: 2, Mark.Tail: 3}
MARK = {1: Mark.Circle, 2: Mark.Directed, 3: Mark.Tail}
STEPS = ['r0', 'r1', 'r2', 'r3', 'r4', 'r5', 'r6', 'r7', 'r8', 'r9', 'r10', 'reset',
         'fix1234', 'fix567', 'fix8910']


def main(out_path, seed, n_cases):
    rng = random.Random(seed)
    with open(out_path, 'w') as f:
        for c in range(n_cases):
            n = rng.randint(9, 16)
            nodes = set(range(n))
            pag = PAG(nodes)
            pag.create_complete_graph(Mark.Circle, nodes)
            sep = SeparationSet(nodes)
            pag.sepset = sep
            ops = []
            keep = rng.uniform(0.15, 0.4)
            pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
            rng.shuffle(pairs)
            for (i, j) in pairs:
                if rng.random() > keep:
                    pag.delete_edge(i, j)
                    ops.append(f'd {i} {j}')
                    if rng.random() < 0.5:
                        z = rng.sample(range(n), rng.randint(0, 3))
                        z = tuple(v for v in z if v not in (i, j))
                        sep.set_sepset(i, j, z)
                        ops.append('s ' + ' '.join(str(v) for v in (i, j) + z))
            edges = [(i, j) for (i, j) in pairs if pag.is_connected(i, j)]
            for _ in range(rng.randint(0, 4 * len(edges))):
                i, j = rng.choice(edges)
                if rng.random() < 0.5: i, j = j, i
                k = rng.choice([1, 1, 2, 2, 2, 3])
                pag.replace_edge_mark(i, j, MARK[k])
                ops.append(f'm {i} {j} {k}')
            step = STEPS[c % len(STEPS)]  # every step equally often
            modified = True
            if step == 'r0':
                pag.orient_v_structures(sep)
            elif step == 'reset':
                pag.reset_orientations(Mark.Circle)
            elif step.startswith('fix'):
                rules = {'fix1234': [1, 2, 3, 4], 'fix567': [5, 6, 7], 'fix8910': [8, 9, 10]}[step]
                pag.maximally_orient_pattern(rules_set=rules)
            else:
                modified = pag.orientation_rules[int(step[1:])]()
            f.write(f'CASE {c}\nNODES {n}\nOPS ' + ';'.join(ops) + f'\nSTEP {step}\nMODIFIED {int(modified)}\nPAG\n')
            for row in pag.get_adj_mat():
                f.write(''.join(str(int(v)) for v in row) + '\n')
            f.write('SETS\n')
            for v in range(n):
                f.write('|'.join(' '.join(str(u) for u in pag._graph[v][m])
                                 for m in (Mark.Circle, Mark.Directed, Mark.Tail)) + '\n')
            f.write('ADJ ' + '|'.join(' '.join(str(u) for u in pag.find_adjacent_nodes(v))
                                      for v in range(n)) + '\nEND\n')


if __name__ == '__main__':
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
