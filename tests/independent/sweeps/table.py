#!/usr/bin/python3
"""Tables from results_<pattern>.json: candidates' validation MAE over the oracle's."""
import json, sys, re, os
from paths import WORK, CALIB  # noqa: F401

DATA = os.path.join(WORK, 'data')
CANDS = ['dlt', 'sdlt', 'refined_nosag', 'refined_arm']

def chosen(stdout):
    m = re.search(r'^chosen (\S+?):', stdout, re.M)
    return m.group(1) if m else '?'

def reason(stdout):
    m = re.search(r'^chosen .*$', stdout, re.M)
    return m.group(0) if m else stdout.strip()[-300:]

def build(name):
    res = json.load(open(f'{WORK}/results_{name}.json'))
    by = {}
    for r in res:
        by.setdefault((r['pat'], r['shape'], r['seed']), {})[r['m']] = r
    lines, flags, oddities = [], [], []
    lines.append('| pattern | shape | seed | oracle mm | dlt | sdlt | refined --no-sag | refined+arm | auto | auto chose | auto/best | auto/refined--no-sag |')
    lines.append('|---|---|---|---|---|---|---|---|---|---|---|---|')
    summary = []
    for (pat, shape, seed), d in by.items():
        orc = json.load(open(f'{DATA}/val_s{seed}_oracle.json'))['oracle_mae_ed_m']
        rat = {}
        for m in CANDS + ['auto']:
            r = d.get(m)
            if r is None or r['solve_rc'] != 0 or 'eval' not in r:
                rat[m] = None
                oddities.append(f'{pat}/{shape}/s{seed} {m}: solve rc {r and r["solve_rc"]}: {(r or {}).get("stderr","")[-300:]} {(r or {}).get("eval_err","")}')
            else:
                rat[m] = r['eval']['mae_ed_m'] / orc
        ok = [rat[m] for m in CANDS if rat[m] is not None]
        best = min(ok) if ok else None
        a = rat['auto']
        ch = chosen(d['auto']['stdout']) if 'auto' in d else '?'
        ab = a / best if (a and best) else None
        an = a / rat['refined_nosag'] if (a and rat['refined_nosag']) else None
        f = lambda v: '-' if v is None else '%.3f' % v
        mark = ''
        if ab is not None and ab > 1.03: mark += ' **>1.03**'
        if an is not None and an > 1.02: mark += ' **>1.02 vs no-sag**'
        lines.append(f'| {pat} | {shape} | {seed} | {orc*1e3:.2f} | ' + ' | '.join(f(rat[m]) for m in CANDS) +
                     f' | {f(a)} | {ch} | {f(ab)}{mark} | {f(an)} |')
        summary.append((pat, shape, seed, ab, an, ch))
        if mark:
            flags.append(f'- {pat}/{shape}/s{seed}: auto/best {f(ab)}, auto/no-sag {f(an)}; auto printed: `{reason(d["auto"]["stdout"])}`')
    return lines, flags, oddities, summary

if __name__ == '__main__':
    for name in sys.argv[1:]:
        lines, flags, odd, summ = build(name)
        print('\n'.join(lines)); print()
        print('flags:'); print('\n'.join(flags) or 'none'); print()
        print('oddities:'); print('\n'.join(odd) or 'none')
        abs_ = [s[3] for s in summ if s[3]]
        print('auto/best: mean %.4f max %.4f; n>1.03: %d / %d' % (sum(abs_) / len(abs_), max(abs_), sum(x > 1.03 for x in abs_), len(abs_)))
