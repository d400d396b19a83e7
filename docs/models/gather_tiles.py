"""Vectors per particle of a gather (each particle's sum over its
neighbours) on 16 lanes, a model for the issue "Pair loops at the
hardware's speed": 2D, 128^2 particles on a lattice jittered by +-JITTER
spacings (1 or more: uniform random positions), a support radius for a
nominal 18 neighbours, equal h. Tiles of M consecutive a against J
consecutive b (M J = 16) in a particle order, over the pairs of
clusters whose boxes lie within the support; a tile is evaluated when
one of its pairs is within the support (the engine's exact test of a
row). Orders: "fine" (a pure 16-bit Morton order of positions), "cells"
(cells of CELLS per support radius in Morton order, fine Morton inside,
as the grid could sort) and "ic" (the cells, the lattice's own order
inside, as the grid sorts today). With GROUPS "cells" the clusters of
M a are cut at the cells (a cell's last one may be short), as the
engine cuts its groups; else anywhere in the order.

    python3 docs/models/gather_tiles.py [JITTER [ORDER [CELLS [GROUPS]]]]   (numpy)

The 1 x 16 rows in the grid's order are today's engine (its measured
lanes in reach, 28-29% on the README job, match the model's).
"""
import numpy as np, sys
rng = np.random.default_rng(1)
side = 128; N = side * side; nb = 18
H = np.sqrt(nb / (np.pi * N))
g = (np.arange(side) + 0.5) / side
x, y = np.meshgrid(g, g); pos = np.stack([x.ravel(), y.ravel()], 1)
jitter = float(sys.argv[1]) if len(sys.argv) > 1 else 0.5
kind = sys.argv[2] if len(sys.argv) > 2 else 'ic'
cells = float(sys.argv[3]) if len(sys.argv) > 3 else 1.0
groups = sys.argv[4] if len(sys.argv) > 4 else 'anywhere'
pos = (pos + rng.uniform(-jitter, jitter, pos.shape) / side) % 1.0 if jitter < 1 else rng.uniform(0, 1, pos.shape)
def spread(v):
    v = v.astype(np.uint64) & 0xffff
    v = (v | (v << 8)) & 0x00FF00FF; v = (v | (v << 4)) & 0x0F0F0F0F
    v = (v | (v << 2)) & 0x33333333; v = (v | (v << 1)) & 0x55555555
    return v
def morton(q): return spread(q[:, 0]) | (spread(q[:, 1]) << np.uint64(1))
fine = morton((pos * (1 << 16)).astype(np.uint64)).astype(np.int64)
nc = int(cells / H); cell = morton(np.floor(pos * nc).astype(np.uint64)).astype(np.int64)
order = {'fine': np.argsort(fine), 'cells': np.lexsort((fine, cell)),
         'ic': np.argsort(cell, kind='stable')}[kind]
pos = pos[order]
def mind(d): return d - np.round(d)
def boxes(c):
    ref = c[:, :1, :]; rel = mind(c - ref)
    lo = rel.min(1) + ref[:, 0]; hi = rel.max(1) + ref[:, 0]
    return (lo + hi) / 2, (hi - lo) / 2
for M, J in [(1, 16), (2, 8), (4, 4)]:
    if groups == 'cells':
        # Each cell's run cut into clusters of M, a short last one padded
        # with copies of its last member that count for nothing.
        cs = cell[order]; ends = np.r_[np.nonzero(np.diff(cs))[0] + 1, N]
        rows = [[min(s0 + k, b - 1) for k in range(M)]
                for a, b in zip(np.r_[0, ends[:-1]], ends) for s0 in range(a, b, M)]
        rows = np.array(rows); real = np.ones(rows.shape, bool)
        real[:, 1:] = rows[:, 1:] != rows[:, :-1]
    else:
        rows = np.arange(N).reshape(-1, M); real = np.ones(rows.shape, bool)
    ci = pos[rows]; cj = pos.reshape(-1, J, 2)
    ca, ea = boxes(ci); cb, eb = boxes(cj)
    evaluated = 0; within = 0
    for s in range(0, len(ca), 512):
        d = np.abs(mind(ca[s:s + 512, None, :] - cb[None, :, :])) - (ea[s:s + 512, None, :] + eb[None, :, :])
        I, Jx = np.nonzero(np.sqrt((np.maximum(d, 0) ** 2).sum(-1)) < H); I = I + s
        r = np.sqrt((mind(ci[I][:, :, None, :] - cj[Jx][:, None, :, :]) ** 2).sum(-1))
        w = ((r < H) & real[I][:, :, None]).reshape(len(I), -1).sum(1)
        evaluated += (w > 0).sum(); within += w.sum()
    print(f"{kind} order, groups cut {groups}, jitter {jitter}, {M} x {J}: {evaluated / N:.2f} vectors per particle, "
          f"{within / evaluated / 16 * 100:.1f}% of their lanes within support ({within / N:.1f} pairs per particle)")
