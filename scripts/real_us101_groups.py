#!/usr/bin/env python3
"""Which real-us101 scenario files share vehicles (standard library only).

Usage: python3 scripts/real_us101_groups.py ../shared/data/real-us101

Prints (1) pairs of files with tracks of the same size whose speed sequences match over 5 (then
10 non-constant) consecutive states, with their position and time offsets (the same vehicle at
the same instants, in each file's own local frame), and the connected sets; (2) pairs sharing
an obstacle id with the same length and width (the same NGSIM vehicle, possibly at other
instants), the list configs/real-us101.toml uses as `groups`.
"""
import gzip, glob, os, sys, xml.etree.ElementTree as ET, itertools, collections
D = sys.argv[1] if len(sys.argv) > 1 else '../shared/data/real-us101'
files=sorted(f for f in glob.glob(D+'/*.xml.gz') if '2020a' not in f)
obs={}
for f in files:
    name=os.path.basename(f).split('.')[0]
    r=ET.parse(gzip.open(f)).getroot()
    lst=[]
    for o in r.iter('obstacle'):
        if o.findtext('role')!='dynamic': continue
        L=o.findtext('shape/rectangle/length'); W=o.findtext('shape/rectangle/width')
        st=[(float(s.findtext('time/exact')),float(s.findtext('position/point/x')),float(s.findtext('position/point/y')),s.findtext('velocity/exact')) for s in o.iter('state')]
        lst.append((o.get('id'),L,W,st))
    obs[name]=lst
idx=collections.defaultdict(set)
for name,lst in obs.items():
    for oid,L,W,st in lst:
        vs=[s[3] for s in st]
        for k in range(len(vs)-4):
            idx[(L,W)+tuple(vs[k:k+5])].add((name,oid))
pairs=collections.Counter()
for key,s in idx.items():
    names={n for n,_ in s}
    if len(names)>1:
        for a,b in itertools.combinations(sorted(s),2):
            if a[0]!=b[0]: pairs[(a,b)]+=1
shared=collections.Counter()
for (a,b),c in pairs.items():
    if c>=3: shared[(a[0],b[0])]+=1
for k,v in sorted(shared.items()): print(k,v)
# components
par={n:n for n in obs}
def find(x):
    while par[x]!=x: x=par[x]
    return x
for (a,b) in shared: par[find(a)]=find(b)
comp=collections.defaultdict(list)
for n in obs: comp[find(n)].append(n)
print(list(comp.values()))
# same local frame? compare positions of a shared pair at matching velocity
for (a,b),c in list(pairs.items())[:3]:
    print(a,b,c)
print('---- strict: non-constant velocity windows of 10, report pair counts and position offsets')
idx=collections.defaultdict(set)
info={}
for name,lst in obs.items():
    for oid,L,W,st in lst:
        vs=[s[3] for s in st]
        info[(name,oid)]=st
        for k in range(len(vs)-9):
            w=tuple(vs[k:k+10])
            if len(set(w))<8: continue
            idx[(L,W)+w].add((name,oid,k))
pairs=collections.defaultdict(list)
for key,s in idx.items():
    for a,b in itertools.combinations(sorted(s),2):
        if a[0]!=b[0]: pairs[((a[0],a[1]),(b[0],b[1]))].append((a[2],b[2]))
shared=collections.defaultdict(list)
for (a,b),ks in pairs.items():
    ka,kb=ks[0]; sa=info[a][ka]; sb=info[b][kb]
    shared[(a[0],b[0])].append((a[1],b[1],round(sa[1]-sb[1],2),round(sa[2]-sb[2],2), round(sa[0]-sb[0],1)))
for k,v in sorted(shared.items()): print(k,len(v),v[:3])
par={n:n for n in obs}
for (a,b) in shared: par[find(a)]=find(b)
comp=collections.defaultdict(list)
for n in obs: comp[find(n)].append(n)
print(list(comp.values()))
print('---- pairs with >=1 same-id vehicle match')
pp=sorted({(a[0],b[0]) for (a,b),ks in pairs.items() if a[1]==b[1]})
for a,b in pp: print(a.replace('USA_US101-','').replace('_1_T-1',''), b.replace('USA_US101-','').replace('_1_T-1',''), len([1 for (x,y),ks in pairs.items() if x[0]==a and y[0]==b and x[1]==y[1]]))
print('---- pairs sharing (id, length, width)')
keys=collections.defaultdict(set)
for name,lst in obs.items():
    for oid,L,W,st in lst: keys[(oid,L,W)].add(name)
cnt=collections.Counter()
for k,ns in keys.items():
    for a,b in itertools.combinations(sorted(ns),2): cnt[(a,b)]+=1
for (a,b),c in sorted(cnt.items()): print(a.replace('USA_US101-','').replace('_1_T-1',''), b.replace('USA_US101-','').replace('_1_T-1',''), c)
