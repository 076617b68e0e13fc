#!/usr/bin/python3
"""All results merged, one table per arm-error shape (rows: sweep pattern x seed). Writes tables.md."""
import json, glob, re, os, table
from paths import WORK, CALIB  # noqa: F401
res = []
for f in sorted(glob.glob(os.path.join(WORK, 'results_*.json'))):
    res += json.load(open(f))
by = {}
for r in res:
    by.setdefault(r['shape'], {}).setdefault((r['pat'], r['seed']), {})[r['m']] = r
out, flags, allab = [], [], []
order = ['none', 'sag', 'sag_linear', 'drop', 'twist', 'backlash', 'kinematic', 'combo']
for shape in order:
    if shape not in by: continue
    out.append(f'\n#### shape `{shape}`\n')
    out.append('| sweep | seed | oracle mm | dlt | sdlt | refined --no-sag | refined+arm | auto | auto chose | auto / best | auto / refined --no-sag |')
    out.append('|---|---|---|---|---|---|---|---|---|---|---|')
    for (pat, seed), d in sorted(by[shape].items()):
        orc = json.load(open(f'{WORK}/data/val_s{seed}_oracle.json'))['oracle_mae_ed_m']
        missing = [m for m in table.CANDS + ['auto'] if 'eval' not in d.get(m, {})]
        if missing:  # a solve or eval that failed: named, not measured
            out.append(f'| {pat} | {seed} | {orc*1e3:.2f} | failed: {", ".join(missing)} |')
            flags.append(f'- `{shape}` / {pat} / seed {seed}: no figures for {", ".join(missing)} (see the solve logs)')
            continue
        rat = {m: d[m]['eval']['mae_ed_m'] / orc for m in table.CANDS + ['auto']}
        best = min(rat[m] for m in table.CANDS); bm = min(table.CANDS, key=lambda m: rat[m])
        ab = rat['auto'] / best; an = rat['auto'] / rat['refined_nosag']
        allab.append((shape, pat, seed, ab, an))
        cells = [('**%.3f**' if m == bm else '%.3f') % rat[m] for m in table.CANDS]
        mark = (' ⚑' if ab > 1.03 else '') + (' ⚑no-sag' if an > 1.02 else '')
        out.append(f'| {pat} | {seed} | {orc*1e3:.2f} | ' + ' | '.join(cells) + f' | {rat["auto"]:.3f} | {table.chosen(d["auto"]["stdout"])} | {ab:.3f}{mark} | {an:.3f} |')
        if ab > 1.03 or an > 1.02:
            flags.append(f'- `{shape}` / {pat} / seed {seed}: auto/best **{ab:.3f}** (best {bm}), auto/no-sag {an:.3f}. Printed: `{table.reason(d["auto"]["stdout"])}`')
open(os.path.join(WORK, 'tables.md'), 'w').write('\n'.join(out) + '\n\n### Flagged cases\n\n' + '\n'.join(flags) + '\n')
n = len(allab)
print('cases', n, 'auto/best>1.03:', sum(a > 1.03 for _, _, _, a, _ in allab), 'auto/no-sag>1.02:', sum(b > 1.02 for *_, b in allab))
print('mean auto/best %.4f, worst %.4f' % (sum(a for *_, a, _ in allab) / n, max(a for *_, a, _ in allab)))
for pat in ['waypoints', 'raster_d2', 'spiral']:
    s = [a for _, p, _, a, _ in allab if p == pat]
    print(pat, 'n', len(s), 'mean %.4f max %.4f >1.03: %d' % (sum(s) / len(s), max(s), sum(x > 1.03 for x in s)))
