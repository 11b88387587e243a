#!/usr/bin/env python3
"""Prints, as Markdown, the numbers behind docs/reproduction.md's claim table, from the output
folder of deploy/experiments/paper.sh (training metrics, the comparison, the 2-head model's
explainability and causal analyses). Standard library only.

Usage: paper_numbers.py [--seeds N] OUT_DIR [MODEL ...]
  (models default: baseline-s0 attention1-s0 attention2-s0 attention4-s0; --seeds: the seeds paper.sh
  trained, default 5)

The output starts with one table of every final checkpoint (<model>-s<seed>, the order of the
report's checkpoints folder) with the plain means of its evaluation episodes (episodes.csv, 100
episodes from seed 1000), then the study over seeds (OUT/study), the head roles and the ICD
edges of the 2-head model on every seed, and the seed-0 details.
"""
import csv
import math
import os
import sys


def rows(path):
    with open(path, newline='') as f:
        return list(csv.DictReader(f))


def num(text):
    try:
        return float(text)
    except ValueError:
        return math.nan


def wall_minutes(metric_rows):
    """Training wall clock: the sum over the runs of a run dir (wall_s restarts on a resume)."""
    wall, prev, seg = 0.0, -1.0, 0.0
    for row in metric_rows:
        w = num(row['wall_s'])
        if w < prev:
            wall += seg
        seg = prev = w
    return (wall + seg) / 60


def training(out, models):
    print('## Training (metrics.csv)\n')
    print('| model | PPO env steps | imitation env steps | wall clock | updates | mean return100 over PPO | '
          'max return100 | final return100 | final crash rate100 |')
    print('|---|---|---|---|---|---|---|---|---|')
    for m in models:
        r = rows(os.path.join(out, m, 'metrics.csv'))
        # A resumed run repeats the versions after its last checkpoint: the later row wins.
        by_version = {int(row['policy_version']): row for row in r}
        ppo = [by_version[v] for v in sorted(by_version) if by_version[v]['phase'] == '2']
        ret = [num(x['ep_return_mean100']) for x in ppo if not math.isnan(num(x['ep_return_mean100']))]
        last = ppo[-1]
        print(f"| {m} | {int(last['env_steps']):,} | {int(last['imitation_env_steps']):,} | "
              f"{wall_minutes(r):.1f} min | {len(by_version)} | {sum(ret) / len(ret):.1f} | {max(ret):.1f} | "
              f"{num(last['ep_return_mean100']):.1f} | {num(last['crash_rate100']):.2f} |")
    print()


METRICS = [('ttc_below_1s_ratio', 'TTC < 1 s ratio'), ('min_ttc_s', 'minimum TTC (s)'),
           ('mean_speed_mps', 'average speed (m/s)'), ('distance_m', 'distance travelled (m)')]


def comparison(out):
    summary = rows(os.path.join(out, 'compare', 'compare_summary.csv'))
    paired = rows(os.path.join(out, 'compare', 'paired_differences.csv'))
    labels = []
    for r in summary:
        if r['label'] not in labels:
            labels.append(r['label'])
    print('## Evaluation: 100 episodes, the same seeds for every model (mean [95% CI])\n')
    print('| metric | ' + ' | '.join(labels) + ' |')
    print('|---|' + '---|' * len(labels))
    for key, name in METRICS:
        cells = []
        for label in labels:
            r = [x for x in summary if x['label'] == label and x['metric'] == key][0]
            cells.append(f"{num(r['mean']):.4g} [{num(r['ci_low']):.3g}, {num(r['ci_high']):.3g}]")
        print(f'| {name} | ' + ' | '.join(cells) + ' |')
    print('\nPaired differences to the baseline (same seeds; mean [95% CI]):\n')
    others = labels[1:]
    print('| metric | ' + ' | '.join(f'{x} - {labels[0]}' for x in others) + ' |')
    print('|---|' + '---|' * len(others))
    for key, name in METRICS:
        cells = []
        for label in others:
            r = [x for x in paired if x['label'] == label and x['metric'] == key][0]
            cells.append(f"{num(r['mean_diff']):+.3g} [{num(r['ci_low']):.3g}, {num(r['ci_high']):.3g}]")
        print(f'| {name} | ' + ' | '.join(cells) + ' |')
    print()


def heads(explain):
    print('## 2-head model: attention share per slot (head_summary.csv)\n')
    r = rows(os.path.join(explain, 'head_summary.csv'))
    print('| slot | presence | head 1 share | head 1 corr. with distance | head 2 share | '
          'head 2 corr. with distance |')
    print('|---|---|---|---|---|---|')
    slots = []
    for x in r:
        if x['slot_name'] not in slots:
            slots.append(x['slot_name'])
    for s in slots:
        h = {x['head']: x for x in r if x['slot_name'] == s}
        print(f"| {s} | {num(h['1']['presence_rate']):.3f} | {num(h['1']['share']):.3f} | "
              f"{num(h['1']['corr_distance']):.2f} | {num(h['2']['share']):.3f} | "
              f"{num(h['2']['corr_distance']):.2f} |")
    print()
    print('Target-lane leader: Pearson r of attention and normalised distance over the 10 s before '
          'each lane change (spatial_correlation.csv):\n')
    print('| subtype | head | points | r |')
    print('|---|---|---|---|')
    for x in rows(os.path.join(explain, 'spatial_correlation.csv')):
        print(f"| {x['type_name']} | {x['head']} | {x['n']} | {num(x['pearson_r']):.2f} |")
    print()


SUBTYPES = [('left_right_to_middle', 'left_leader'), ('left_middle_to_left', 'left_leader'),
            ('right_left_to_middle', 'right_leader'), ('right_middle_to_right', 'right_leader')]


def temporal(explain):
    print('## 2-head model: mean attention around the lane-change point (temporal_mean_*.csv)\n')
    print('Target-lane leader and current leader at -10 s, -2 s and -0.2 s (the last step in the '
          'source lane: from the point on, the slots are those of the new lane, where the target-lane '
          'leader is the leader), and where in [-10 s, -0.2 s] the target leader\'s mean peaks.\n')
    print('| subtype | lane changes with data at -10 s / 0 s | head | target leader -10 / -2 / -0.2 s | peak at | '
          'current leader -10 / -2 / -0.2 s |')
    print('|---|---|---|---|---|---|')
    for st, target in SUBTYPES:
        path = os.path.join(explain, f'temporal_mean_{st}.csv')
        if not os.path.exists(path):
            continue
        r = rows(path)

        def at(t, col):
            x = [y for y in r if abs(num(y['rel_time_s']) - t) < 1e-6]
            return num(x[0][col]) if x else math.nan
        n0 = [y['n'] for y in r if abs(num(y['rel_time_s'])) < 1e-6]
        counts = f"{r[0]['n']} / {n0[0] if n0 else '?'}"
        for h in (1, 2):
            tcol, ccol = f'h{h}_{target}_mean', f'h{h}_leader_mean'
            pre = [(num(y['rel_time_s']), num(y[tcol])) for y in r if -10 <= num(y['rel_time_s']) < -1e-9]
            pre = [p for p in pre if not math.isnan(p[1])]
            peak = max(pre, key=lambda p: p[1]) if pre else (math.nan, math.nan)
            print(f"| {st} | {counts} | {h} | {at(-10, tcol):.2f} / {at(-2, tcol):.2f} / {at(-0.2, tcol):.2f} | "
                  f"{peak[0]:.1f} s | {at(-10, ccol):.2f} / {at(-2, ccol):.2f} / {at(-0.2, ccol):.2f} |")
    print()


def causal(causal_dir):
    print('## 2-head model: ICD (spatial) and TS-ICD (temporal) per subtype, head 1 (causal_summary.csv)\n')
    print('| analysis | subtype | outcome | lane changes | samples | nodes | left out (no attention) | edges |')
    print('|---|---|---|---|---|---|---|---|')
    for x in rows(os.path.join(causal_dir, 'causal_summary.csv')):
        edges = x['pag'] if x['pag'] else ('none' if x['outcome'] == 'ok' else x['message'])
        print(f"| {x['analysis']} | {x['type_name']} | {x['outcome']} | {x['lane_changes']} | {x['samples']} | "
              f"{x['nodes']} | {x['excluded_slots']} | {edges} |")
    print()


GROUPS = ['baseline', 'attention1', 'attention2', 'attention4']
CHECKPOINT_COLUMNS = [('ttc_below_1s_ratio', 'TTC < 1 s ratio'), ('min_ttc_s', 'minimum TTC (s)'),
                      ('mean_speed_mps', 'average speed (m/s)'), ('distance_m', 'distance travelled (m)'),
                      ('crashed', 'crash rate'), ('offroad', 'off-road rate'), ('episode_return', 'return')]


def checkpoints(out, n_seeds):
    """The table every checkpoint file's re-evaluation is checked against: plain means of
    episodes.csv (the minimum TTC uncapped, as episodes.csv has it)."""
    print('| checkpoint | ' + ' | '.join(name for _, name in CHECKPOINT_COLUMNS) + ' |')
    print('|' + '---|' * (len(CHECKPOINT_COLUMNS) + 1))
    for g in GROUPS:
        for seed in range(n_seeds):
            m = f'{g}-s{seed}'
            path = os.path.join(out, 'eval', m, 'episodes.csv')
            if not os.path.exists(path):
                continue
            r = rows(path)
            cells = []
            for key, _ in CHECKPOINT_COLUMNS:
                v = sum(num(x[key]) for x in r) / len(r)
                cells.append(f'{v:.6g}')
            print(f'| {m} | ' + ' | '.join(cells) + ' |')
    print()
    print('Plain means over the 100 evaluation episodes of each checkpoint (`avdrl-evaluator run --checkpoint '
          'docs/reproduction/checkpoints/<checkpoint>.pb --episodes 100 --seed 1000`, mean actions); the minimum '
          'TTC is the mean of episodes.csv\'s `min_ttc_s` as recorded (the evaluator\'s summaries cap it at '
          '30 s).\n')


def study(out):
    path = os.path.join(out, 'study.md')
    if not os.path.exists(path):
        return
    print('## The study over seeds (avdrl-evaluator study)\n')
    print('Each model\'s seed means (each over the same 100 episodes), their mean over seeds and a 95% interval '
          'over seeds: Student\'s t for means, a hierarchical bootstrap (seeds, then episodes; 10,000 draws) for '
          'rates and ratios, which stays inside [0, 1]. Differences: each attention model minus the baseline, '
          'Welch\'s t test over the seed means (p), the interval Welch\'s, or the bootstrap\'s for rates and '
          'ratios. Minimum TTC capped at 30 s here.\n')
    with open(path) as f:
        print(f.read())
    print()


def head_roles(out, n_seeds):
    """Which head attends to what, seed by seed (head labels are arbitrary: a role is a pattern)."""
    found = [s for s in range(n_seeds)
             if os.path.exists(os.path.join(out, 'eval', f'attention2-s{s}', 'explain', 'head_summary.csv'))]
    if not found:
        return
    print('## 2-head model: head roles on every seed (explain/head_summary.csv)\n')
    print('Share of each head\'s attention on the ego, the leader and the other slots, and the Pearson r of the '
          'leader\'s attention with its distance. The "ego head" is the head with the larger share on the ego.\n')
    print('| seed | head | ego | leader | left leader | right leader | followers | leader corr. with distance | role |')
    print('|---|---|---|---|---|---|---|---|---|')
    for s in found:
        r = rows(os.path.join(out, 'eval', f'attention2-s{s}', 'explain', 'head_summary.csv'))
        share = {(x['head'], x['slot_name']): num(x['share']) for x in r}
        corr = {(x['head'], x['slot_name']): num(x['corr_distance']) for x in r}
        ego_head = max(('1', '2'), key=lambda h: share[(h, 'ego')])
        for h in ('1', '2'):
            followers = sum(share[(h, k)] for k in ('follower', 'left_follower', 'right_follower'))
            role = 'ego head' if h == ego_head else 'surroundings head'
            print(f"| {s} | {h} | {share[(h, 'ego')]:.3f} | {share[(h, 'leader')]:.3f} | "
                  f"{share[(h, 'left_leader')]:.3f} | {share[(h, 'right_leader')]:.3f} | {followers:.3f} | "
                  f"{corr[(h, 'leader')]:.2f} | {role} |")
    print()


def head_of(out, seed, role):
    """The head ('1' or '2') of a role on a seed: 'ego' has the larger share on the ego."""
    r = rows(os.path.join(out, 'eval', f'attention2-s{seed}', 'explain', 'head_summary.csv'))
    ego = {x['head']: num(x['share']) for x in r if x['slot_name'] == 'ego'}
    return max(ego, key=ego.get) if role == 'ego' else min(ego, key=ego.get)


def explain_seeds(out, n_seeds):
    """Figures 7 and 8 of the 2-head model on every seed: the target-lane leader's attention against
    its distance (Pearson r per subtype, head) and around the lane-change point (rise, peak, the
    current leader's change)."""
    found = [s for s in range(n_seeds)
             if os.path.exists(os.path.join(out, 'eval', f'attention2-s{s}', 'explain', 'spatial_correlation.csv'))]
    if not found:
        return
    print('## 2-head model: attention and distance on every seed (Figure 7; explain/spatial_correlation.csv)\n')
    print('Pearson r of the target-lane leader\'s attention with its normalised distance over the 10 s before each '
          'lane change (negative: more attention when closer, the paper\'s reading), by head role.\n')
    print('| seed | subtype | points | r, surroundings head | r, ego head |')
    print('|---|---|---|---|---|')
    for s in found:
        sur, ego = head_of(out, s, 'surroundings'), head_of(out, s, 'ego')
        r = rows(os.path.join(out, 'eval', f'attention2-s{s}', 'explain', 'spatial_correlation.csv'))
        for st, _ in SUBTYPES:
            x = {y['head']: y for y in r if y['type_name'] == st}
            if not x or int(x[sur]['n']) < 10:
                continue
            print(f"| {s} | {st} | {x[sur]['n']} | {num(x[sur]['pearson_r']):.2f} | {num(x[ego]['pearson_r']):.2f} |")
    print()
    print('## 2-head model: around the lane-change point on every seed (Figure 8; explain/temporal_mean_*.csv)\n')
    print('Mean attention of the target-lane leader at -10 s and -0.2 s (the last step in the source lane) and '
          'its peak in [-10 s, -0.2 s]; the current leader at -10 s and -0.2 s; subtypes with at least 10 lane '
          'changes with data at -10 s.\n')
    print('| seed | subtype | lane changes (-10 s) | head role | target leader -10 s / -0.2 s (peak at) | '
          'current leader -10 s / -0.2 s |')
    print('|---|---|---|---|---|---|')
    for s in found:
        for st, target in SUBTYPES:
            path = os.path.join(out, 'eval', f'attention2-s{s}', 'explain', f'temporal_mean_{st}.csv')
            if not os.path.exists(path):
                continue
            r = rows(path)
            if int(r[0]['n']) < 10:
                continue

            def at(t, col):
                x = [y for y in r if abs(num(y['rel_time_s']) - t) < 1e-6]
                return num(x[0][col]) if x else math.nan
            for role in ('surroundings', 'ego'):
                h = head_of(out, s, role)
                tcol, ccol = f'h{h}_{target}_mean', f'h{h}_leader_mean'
                pre = [(num(y['rel_time_s']), num(y[tcol])) for y in r if -10 <= num(y['rel_time_s']) < -1e-9]
                pre = [p for p in pre if not math.isnan(p[1])]
                peak = max(pre, key=lambda p: p[1]) if pre else (math.nan, math.nan)
                print(f"| {s} | {st} | {r[0]['n']} | {role} (head {h}) | {at(-10, tcol):.2f} / {at(-0.2, tcol):.2f} "
                      f"({peak[0]:.1f} s) | {at(-10, ccol):.2f} / {at(-0.2, ccol):.2f} |")
    print()


def icd_seeds(out, n_seeds):
    """The ICD edges at the ego per subtype, on every seed, for the head the paper analyses (head 1)
    and for the surroundings head (the head with the smaller ego share)."""
    base = os.path.join(out, 'causal_seeds')
    if not os.path.isdir(base):
        return
    print('## 2-head model: ICD edges at the ego on every seed (causal_seeds/s<seed>-h<head>)\n')
    print('Spatial ICD per lane-change subtype; the edges that touch the ego, and in how many seeds each holds. '
          '"head 1" is the paper\'s choice; "surroundings head" is, per seed, the head with the smaller share on '
          'the ego (see the head roles above).\n')
    for which in ('head 1', 'surroundings head'):
        count = {}
        outcomes = {}
        seeds_done = 0
        for s in range(n_seeds):
            hs = os.path.join(out, 'eval', f'attention2-s{s}', 'explain', 'head_summary.csv')
            h = '1'
            if which != 'head 1' and os.path.exists(hs):
                r = rows(hs)
                ego = {x['head']: num(x['share']) for x in r if x['slot_name'] == 'ego'}
                h = min(('1', '2'), key=lambda k: ego[k])
            d = os.path.join(base, f's{s}-h{h}')
            if not os.path.exists(os.path.join(d, 'causal_edges.csv')):
                continue
            seeds_done += 1
            for x in rows(os.path.join(d, 'causal_summary.csv')):
                outcomes.setdefault((x['analysis'], x['type_name']), []).append(
                    f"s{s}: {x['outcome']} ({x['lane_changes']} lane changes)")
            for x in rows(os.path.join(d, 'causal_edges.csv')):
                if 'ego' not in (x['from'], x['to']):
                    continue
                other = x['to'] if x['from'] == 'ego' else x['from']
                key = (x['analysis'], x['type_name'], other)
                count.setdefault(key, []).append(s)
        if not seeds_done:
            continue
        print(f'### {which} ({seeds_done} seeds)\n')
        print('| analysis | subtype | ego adjacent to | seeds with the edge |')
        print('|---|---|---|---|')
        for (a, t, o), ss in sorted(count.items(), key=lambda kv: (kv[0][0], kv[0][1], -len(kv[1]))):
            print(f"| {a} | {t} | {o} | {len(ss)} of {seeds_done} ({', '.join(f's{x}' for x in ss)}) |")
        print()
        print('Outcomes per subtype: ' + '; '.join(f"{a} {t}: {', '.join(v)}" for (a, t), v in sorted(outcomes.items())) +
              '\n')


def main():
    args = sys.argv[1:]
    n_seeds = 5
    if args[:1] == ['--seeds']:
        n_seeds = int(args[1])
        args = args[2:]
    if not args:
        sys.exit(__doc__)
    out = args[0]
    models = args[1:] or ['baseline-s0', 'attention1-s0', 'attention2-s0', 'attention4-s0']
    checkpoints(out, n_seeds)
    study(out)
    head_roles(out, n_seeds)
    explain_seeds(out, n_seeds)
    icd_seeds(out, n_seeds)
    training(out, models)
    comparison(out)
    explain = os.path.join(out, 'eval', next((m for m in models if m.startswith('attention2')), 'attention2'),
                           'explain')
    heads(explain)
    temporal(explain)
    if os.path.exists(os.path.join(out, 'causal', 'causal_summary.csv')):
        causal(os.path.join(out, 'causal'))


if __name__ == '__main__':
    main()
