"""Writes random operation sequences on Python sets of small ints and the iteration order after each
step (py_set_cases.txt), for checking common/causal/py_set.h against the running CPython.

Usage: python3 make_py_set_cases.py OUT SEED N_CASES
The file must be written by CPython 3.11 (the version causality-lab's reference cases come from).

Format, one case per CASE ... END block; sets are numbered 0..5 and start empty:
  A s k        s.add(k)
  D s k        s.discard(k)
  L s k...     s = set([k, ...])
  C s t        s = t.copy()
  U s t u      s = t | u
  I s t u      s = t & u
  S s t u      s = t - u
  P s t        s.update(t)
  Q s t        s.difference_update(t)
  E s k...     list(s) must be [k, ...]
"""
import random
import sys

assert sys.version_info[:2] == (3, 11), 'write the file with CPython 3.11'


def main(out_path, seed, n_cases):
    rng = random.Random(seed)
    with open(out_path, 'w') as f:
        for _ in range(n_cases):
            span = rng.choice([8, 16, 30, 64, 100, 300])
            sets = [set() for _ in range(6)]
            f.write('CASE\n')
            for _ in range(rng.randint(10, 60)):
                op = rng.choice('AAAAADDDLCUISSPQ')
                s = rng.randrange(6)
                t = rng.randrange(6)
                u = rng.randrange(6)
                if op == 'A':
                    k = rng.randrange(span)
                    sets[s].add(k)
                    line = f'A {s} {k}'
                elif op == 'D':
                    pool = list(sets[s])
                    k = rng.choice(pool) if pool and rng.random() < 0.8 else rng.randrange(span)
                    sets[s].discard(k)
                    line = f'D {s} {k}'
                elif op == 'L':
                    ks = [rng.randrange(span) for _ in range(rng.randint(0, 25))]
                    sets[s] = set(ks)
                    line = 'L ' + ' '.join(str(v) for v in [s] + ks)
                elif op == 'C':
                    sets[s] = sets[t].copy()
                    line = f'C {s} {t}'
                elif op == 'U':
                    sets[s] = sets[t] | sets[u]
                    line = f'U {s} {t} {u}'
                elif op == 'I':
                    sets[s] = sets[t] & sets[u]
                    line = f'I {s} {t} {u}'
                elif op == 'S':
                    sets[s] = sets[t] - sets[u]
                    line = f'S {s} {t} {u}'
                elif op == 'P':
                    if s == t:
                        continue
                    sets[s].update(sets[t])
                    line = f'P {s} {t}'
                else:
                    if s == t:
                        continue
                    sets[s].difference_update(sets[t])
                    line = f'Q {s} {t}'
                f.write(line + '\n')
                f.write('E ' + ' '.join(str(v) for v in [s] + list(sets[s])) + '\n')
            f.write('END\n')


if __name__ == '__main__':
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
