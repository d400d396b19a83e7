"""Lane use of M x J pair tiles (M a-particles against J b-particles in one
16-lane vector) in 2D, a model for the issue "Pair loops at the hardware's
speed": 128^2 particles on a lattice jittered by +-JITTER spacings (1 or
more: uniform random positions), a support radius for a nominal 18
neighbours (the jittered lattice has 20-21), equal h, half lists (each
unordered pair once), tiles of consecutive particles in an order, kept
where the clusters' boxes lie within the support. Orders: "cells" (cells
of one support radius in Morton order, fine Morton inside, as the
simulation's grid sorts) and "fine" (a pure 16-bit Morton order).
Prints the 16-lane vectors evaluated per particle and the share of their
lanes that hold a pair within support.

    python3 docs/models/tile_lanes.py [JITTER]     (numpy; default 0.1)
"""
import numpy as np, sys
rng=np.random.default_rng(1)
side=128; N=side*side; nb=18
H=np.sqrt(nb/(np.pi*N))          # support radius (equal h)
g=(np.arange(side)+0.5)/side
x,y=np.meshgrid(g,g); pos=np.stack([x.ravel(),y.ravel()],1)
J_=float(sys.argv[1]) if len(sys.argv)>1 else 0.1
pos=(pos+rng.uniform(-J_,J_,pos.shape)/side)%1.0 if J_<1 else rng.uniform(0,1,pos.shape)
def part1by1(v):
    v=v.astype(np.uint64)&0xffff
    v=(v|(v<<8))&0x00FF00FF; v=(v|(v<<4))&0x0F0F0F0F; v=(v|(v<<2))&0x33333333; v=(v|(v<<1))&0x55555555
    return v
def morton(p,bits):
    q=(p*(1<<bits)).astype(np.uint64)
    return part1by1(q[:,0])|(part1by1(q[:,1])<<np.uint64(1))
def order(kind):
    if kind=='fine': return np.argsort(morton(pos,16),kind='stable')
    # cells of about the support (as the grid: one cell per support radius), Morton of cells, fine inside
    nc=int(1.0/H); c=np.floor(pos*nc).astype(np.int64)
    ck=morton((c+0.5)/nc,8).astype(np.int64); fk=morton(pos,16).astype(np.int64)
    return np.lexsort((fk,ck))
def mind(d): return d-np.round(d)
def tiles(M,J,kind):
    p=pos[order(kind)]
    ci=p.reshape(-1,M,2); cj=p.reshape(-1,J,2)
    def boxes(c):
        # boxes with minimum-image extents around the first particle
        ref=c[:,:1,:]; rel=mind(c-ref); lo=rel.min(1)+ref[:,0]; hi=rel.max(1)+ref[:,0]
        return (lo+hi)/2,(hi-lo)/2
    ca,ea=boxes(ci); cb,eb=boxes(cj)
    nt=0; within=0
    for s in range(0,len(ca),256):
        d=np.abs(mind(ca[s:s+256,None,:]-cb[None,:,:]))-(ea[s:s+256,None,:]+eb[None,:,:])
        gap=np.sqrt((np.maximum(d,0)**2).sum(-1))
        I,Jx=np.nonzero(gap<H)
        I=I+s
        # half list: particle pairs counted once overall: keep tile if its first i index < first j index, or overlapping (diagonal) tiles
        ia=I*M; jb=Jx*J
        keep=(ia<jb+J)   # tiles whose i range starts before the j range ends (upper half incl. diagonal)
        I,Jx=I[keep],Jx[keep]
        nt+=len(I)
        a=ci[I][:,:,None,:]; b=cj[Jx][:,None,:,:]
        r=np.sqrt((mind(a-b)**2).sum(-1))
        ai=(I*M)[:,None,None]+np.arange(M)[None,:,None]; bj=(Jx*J)[:,None,None]+np.arange(J)[None,None,:]
        within+=((r<H)&(ai<bj)).sum()
    pairs=within
    return nt*M*J/N/16, pairs/(nt*M*J)
for M,J in [(1,16),(2,8),(4,4)]:
    for kind in ['cells','fine']:
        v,f=tiles(M,J,kind)
        print(f"{M}x{J} {kind:5s}: {v:.2f} vectors of 16 lanes per particle, {100*f:.1f}% of lanes a pair within support (half pairs)")
