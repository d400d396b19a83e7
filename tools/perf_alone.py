#!/usr/bin/env python3
"""How much of a 2-thread run one pool thread works alone while the other
waits, and in which phases.

    perf record -e cpu-clock -F 20000 -g -o perf.data simd-sph run sedov --threads 2 ...
    perf script -i perf.data -F tid,time,ip,sym > perf.txt
    python3 tools/perf_alone.py perf.txt [TOLERANCE_S]

The two busiest threads are the pool's. Each busy sample of one is paired
with the other's nearest sample in time (within TOLERANCE_S, default 50 us:
at 20 kHz each thread is sampled every 50 us); it is "alone" when that one
is idle. Idle: the leaf-most deciding frame is rayon's polling or sleep (a
worker that runs a job it stole while polling is busy). A phase is the
first simd_sph frame from the leaf that is not a closure or the parallel
plumbing. Per-thread counts alone cannot tell serial from parallel work
here: each sub-step is a job the pool's next free worker takes, so serial
code runs on both threads in turn.
"""
import bisect
import collections
import re
import sys

IDLE = ('sched_yield', 'find_work', 'wait_until', 'steal', 'crossbeam',
        'rayon_core::sleep', 'futex', '__schedule', 'yield_now')
HEADER = re.compile(r'^\s*\d+\s+[\d.]+:')
WORK = re.compile(r'simd_sph|try_fold|call_mut|fold|mem(move|set|cpy)|sort')
PLUMBING = re.compile(r'call_mut|closure|rayon|core::|alloc::|std::|FnOnce|crossbeam|parallel::'
                      r'|pieces_into|each_chunk|in_pool|run_in|erased|try_fold|fold|Iterator')


def label(stack):
    work = False
    for f in stack:
        if any(x in f for x in IDLE) and not work:
            return 'IDLE'
        if WORK.search(f) and 'simd_sph::parallel' not in f and 'with_worker_awake' not in f:
            work = True
        g = re.sub(r'<[^<>]*>', '', re.sub(r'<[^<>]*>', '', f))
        if 'simd_sph' in g and not PLUMBING.search(g.split('::')[-1]):
            return g[-60:]
    return '?'


def main():
    path = sys.argv[1]
    tol = float(sys.argv[2]) if len(sys.argv) > 2 else 5e-5
    samples, cur, stack = [], None, []
    for line in open(path, errors='replace'):
        if not line.strip():
            continue
        # A sample's first line: the thread id (perf pads it with spaces)
        # and the time; its frames follow, indented further.
        if HEADER.match(line):
            if cur:
                samples.append((cur[0], cur[1], stack))
            parts = line.split()
            cur, stack = (parts[0], float(parts[1].rstrip(':'))), []
        else:
            p = line.strip().split(None, 1)
            stack.append(p[1] if len(p) > 1 else '?')
    if cur:
        samples.append((cur[0], cur[1], stack))
    by = collections.Counter(t for t, _, _ in samples)
    tids = [t for t, _ in by.most_common(2)]
    lab = {t: sorted((tm, label(st)) for tt, tm, st in samples if tt == t) for t in tids}
    times = {t: [x for x, _ in lab[t]] for t in tids}
    alone, together, busy = collections.Counter(), collections.Counter(), 0
    for i, t in enumerate(tids):
        o = tids[1 - i]
        for tm, name in lab[t]:
            if name == 'IDLE':
                continue
            j = bisect.bisect_left(times[o], tm)
            near = [k for k in (j - 1, j) if 0 <= k < len(times[o])]
            if not near:
                continue
            k = min(near, key=lambda k: abs(times[o][k] - tm))
            if abs(times[o][k] - tm) > tol:
                continue
            busy += 1
            (alone if lab[o][k][1] == 'IDLE' else together)[name] += 1
    n = sum(alone.values())
    print(f"busy samples paired {busy}, alone {n} ({100 * n / max(busy, 1):.1f}%)")
    print(" alone  with the other  phase")
    for name, v in alone.most_common(30):
        print(f"{v:6d} {together[name]:6d}  {name}")


if __name__ == '__main__':
    main()
