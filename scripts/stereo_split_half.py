#!/usr/bin/env python3
"""Split-half check of the stereo covariance on images without a truth.

Calibrates disjoint halves of the board pairs with `mmcal calibrate-stereo`
and compares the two estimates' difference with the sum of their reported
covariances: if the covariances are honest, the difference's NEES is
chi-square with d degrees of freedom (mean d). Prints each split and the
mean NEES of each camera's (fx, fy, cx, cy), its (k1, k2, p1, p2) and the
rig's translation (docs/stereo-calibration.md, "Errors the corners share").

  scripts/stereo_split_half.py --dir DIR --target target.yaml \\
      [--mmcal build/tools/mmcal] [--splits 12] [-- extra calibrate-stereo flags]

DIR holds leftNN.* and rightNN.* pairs (OpenCV's sample naming). The first
two splits are odd/even and first/second half, the rest random halves
(fixed seed). A split that a half cannot calibrate is reported and skipped.
Needs PyYAML only.
"""
import argparse
import glob
import os
import random
import re
import subprocess
import sys
import tempfile

import yaml


def solve(a, b):
    """a x = b by Gaussian elimination with partial pivoting (small d)."""
    n = len(b)
    m = [list(a[i]) + [b[i]] for i in range(n)]
    for i in range(n):
        p = max(range(i, n), key=lambda r: abs(m[r][i]))
        m[i], m[p] = m[p], m[i]
        for r in range(n):
            if r != i:
                f = m[r][i] / m[i][i]
                for c in range(i, n + 1):
                    m[r][c] -= f * m[i][c]
    return [m[i][n] / m[i][i] for i in range(n)]


def calibrate(args, pairs, left, right):
    d = tempfile.mkdtemp(prefix='mmcal_split_')
    for k in pairs:
        for src in (left[k], right[k]):
            os.symlink(os.path.abspath(src), os.path.join(d, os.path.basename(src)))
    out = os.path.join(d, 'out')
    run = subprocess.run(
        [args.mmcal, 'calibrate-stereo', '--left', os.path.join(d, 'left*'),
         '--right', os.path.join(d, 'right*'), '--target', args.target,
         '--out', out] + args.extra, capture_output=True, text=True)
    if run.returncode != 0:
        return None
    y = yaml.safe_load(open(os.path.join(out, 'stereo.yaml')))
    u = y['uncertainty']
    names = u['names']
    n = len(names)
    flat = u['covariance_row_major']
    cov = [flat[i * n:(i + 1) * n] for i in range(n)]
    values = {}
    for side in ('left', 'right'):
        for k, v in zip(y['parameter_order'], y['cameras'][side]['intrinsics']):
            values[f'{side}_{k}'] = v
    for i, a in enumerate('xyz'):
        values[f'right_from_left_t{a}'] = y['right_from_left']['translation_m'][i]
    return names, cov, values


GROUPS = {
    'K left': ['left_fx', 'left_fy', 'left_cx', 'left_cy'],
    'K right': ['right_fx', 'right_fy', 'right_cx', 'right_cy'],
    'dist left': ['left_k1', 'left_k2', 'left_p1', 'left_p2'],
    'dist right': ['right_k1', 'right_k2', 'right_p1', 'right_p2'],
    'translation': ['right_from_left_tx', 'right_from_left_ty',
                    'right_from_left_tz'],
}


def main():
    argv = sys.argv[1:]
    extra = []
    if '--' in argv:
        extra = argv[argv.index('--') + 1:]
        argv = argv[:argv.index('--')]
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--dir', required=True)
    ap.add_argument('--target', required=True)
    ap.add_argument('--mmcal', default='build/tools/mmcal')
    ap.add_argument('--splits', type=int, default=12)
    args = ap.parse_args(argv)
    args.extra = extra
    number = re.compile(r'(left|right)(\d+)\.')
    left, right = {}, {}
    for f in sorted(glob.glob(os.path.join(args.dir, '*'))):
        m = number.search(os.path.basename(f))
        if m:
            (left if m.group(1) == 'left' else right)[m.group(2)] = f
    ids = sorted(set(left) & set(right))
    if len(ids) < 6:
        sys.exit(f'{args.dir}: expected at least 6 leftNN/rightNN pairs, got {len(ids)}')
    half = len(ids) // 2
    splits = [(ids[0::2], ids[1::2]), (ids[:half], ids[half:])]
    rng = random.Random(7)
    while len(splits) < args.splits:
        a = sorted(rng.sample(ids, half))
        splits.append((a, [i for i in ids if i not in a]))
    nees = {g: [] for g in GROUPS}
    for a, b in splits:
        ra, rb = calibrate(args, a, left, right), calibrate(args, b, left, right)
        if ra is None or rb is None:
            print(' '.join(a), '| a half did not calibrate; skipped')
            continue
        line = []
        for g, keys in GROUPS.items():
            if not all(k in ra[0] and k in rb[0] for k in keys):
                continue
            ia = [ra[0].index(k) for k in keys]
            ib = [rb[0].index(k) for k in keys]
            diff = [ra[2][k] - rb[2][k] for k in keys]
            c = [[ra[1][i][j] + rb[1][k][l] for j, l in zip(ia, ib)]
                 for i, k in zip(ia, ib)]
            x = solve(c, diff)
            value = sum(d * xi for d, xi in zip(diff, x))
            nees[g].append(value)
            line.append(f'{g} {value:6.2f}')
        print(' '.join(a), '|', '; '.join(line))
    for g, v in nees.items():
        if v:
            print(f'mean NEES {g}: {sum(v) / len(v):.2f} over {len(v)} splits '
                  f'(dof {len(GROUPS[g])})')


if __name__ == '__main__':
    main()
