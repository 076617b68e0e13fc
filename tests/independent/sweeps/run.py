#!/usr/bin/python3
"""Solve every candidate with tdh-calib (TDH_CALIB) for each (pattern, shape, seed), eval against the validation set."""
import subprocess, json, os, sys, re, itertools
from paths import WORK, CALIB  # noqa: F401
from concurrent.futures import ThreadPoolExecutor

TOOL = CALIB
DATA = os.path.join(WORK, 'data')
WH = ['--width', '800', '--height', '600']
METHODS = {
    'dlt': ['--method', 'dlt'],
    'sdlt': ['--method', 'sdlt'],
    'refined_nosag': ['--method', 'refined', '--no-sag'],
    'refined_arm': ['--method', 'refined', '--sag-reference-d2', '1.4'],
    'auto': ['--method', 'auto', '--sag-reference-d2', '1.4'],
}

def job(args):
    pat, shape, seed, m = args
    d = f'{DATA}/{pat}/{shape}/s{seed}'
    out = f'{d}/{m}.yaml'
    cmd = [TOOL, 'solve', '--samples', f'{d}/calib.csv', '--out', out] + METHODS[m] + WH
    p = subprocess.run(cmd, capture_output=True, text=True)
    open(f'{d}/{m}.solve.log', 'w').write(' '.join(cmd) + '\n--- rc %d\n' % p.returncode + p.stdout + '\n--- stderr\n' + p.stderr)
    res = dict(pat=pat, shape=shape, seed=seed, m=m, solve_rc=p.returncode, stdout=p.stdout, stderr=p.stderr)
    if p.returncode == 0:
        e = subprocess.run([TOOL, 'eval', '--model', out, '--samples', f'{DATA}/val_s{seed}.csv', '--json'],
                           capture_output=True, text=True)
        res['eval_rc'] = e.returncode
        try:
            res['eval'] = json.loads(e.stdout.strip().splitlines()[-1])
        except Exception:
            res['eval_err'] = e.stdout + e.stderr
    return res

def main():
    pats = sys.argv[1].split(',') if len(sys.argv) > 1 else ['waypoints']
    seeds = [1, 2, 3]
    shapes = sys.argv[2].split(',') if len(sys.argv) > 2 else ['none', 'sag', 'drop', 'twist', 'backlash', 'kinematic', 'combo']
    jobs = list(itertools.product(pats, shapes, seeds, METHODS))
    with ThreadPoolExecutor(2) as ex:
        res = list(ex.map(job, jobs))
    name = '_'.join(pats) + ('_' + sys.argv[2].replace(',', '_') if len(sys.argv) > 2 else '')
    json.dump(res, open(f'{WORK}/results_{name}.json', 'w'), indent=1)
    print('done', len(res))

if __name__ == '__main__':
    main()
