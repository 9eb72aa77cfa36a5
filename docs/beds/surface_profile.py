#!/usr/bin/env python3
"""The free surface of a bed file across the container: for each 5 cm ring
about the axis, the mean of the ten highest grain tops (m). Used in
beds/README.md for the cohesive bowl. Usage: surface_profile.py BED..."""
import sys, math
for f in sys.argv[1:]:
    pts=[]; inat=False
    for line in open(f):
        if line.startswith('Atoms'): inat=True; continue
        if inat:
            p=line.split()
            if len(p)>=7:
                d=float(p[2]); x,y,z=map(float,p[4:7]); pts.append((math.hypot(x,y), z+d/2))
    bins=[0,0.05,0.1,0.15,0.2,0.25,0.3,0.35,0.4,0.45]
    tops=[]
    for a,b in zip(bins,bins[1:]):
        zs=sorted([t for r,t in pts if a<=r<b], reverse=True)
        # the mean of the 10 highest tops in the ring (less noisy than the max)
        tops.append(sum(zs[:10])/max(1,len(zs[:10])) if zs else float('nan'))
    print(f, len(pts), ' '.join(f'{t:.3f}' for t in tops))
