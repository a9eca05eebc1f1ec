#!/usr/bin/env python3
"""Markdown table of (argv[2]: the model column's header) scripts/real_us101_per_file.sh's output: per file and pooled RMSE at 1-5 s, and the model/CV ratios (mean, spread over files)."""
import sys
import json,re,math,statistics
rows=[]
for l in open(sys.argv[1]):
    p=l.split()
    if len(p)<3: continue
    name=p[0].replace('USA_US101-','').replace('_1_T-1','')
    cv=json.loads(re.search(r'CV=(\{.*?\}) CA=',l).group(1))
    ca=json.loads(re.search(r'CA=(\{.*?\}) MODEL=',l).group(1))
    m=json.loads(re.search(r'MODEL=(.*)$',l).group(1))
    rows.append((name,int(p[1]),cv['rmse_m'],ca['rmse_m'],m['rmse_m']))
f=lambda v:' / '.join(f'{x:.2f}' for x in v)
label=sys.argv[2] if len(sys.argv)>2 else 'shipped sim model'
print(f'| file | windows | CV | CA | {label} | model / CV at 5 s |')
print('|---|---|---|---|---|---|')
for r in rows: print(f'| {r[0]} | {r[1]} | {f(r[2])} | {f(r[3])} | {f(r[4])} | {r[4][4]/r[2][4]:.2f} |')
n=sum(r[1] for r in rows)
pooled=lambda k:[math.sqrt(sum(r[1]*r[k][h]**2 for r in rows)/n) for h in range(5)]
print(f'| pooled | {n} | {f(pooled(2))} | {f(pooled(3))} | {f(pooled(4))} | {pooled(4)[4]/pooled(2)[4]:.2f} |')
for h in (0,4):
    ratio=[r[4][h]/r[2][h] for r in rows]
    print(f'model/CV at {h+1} s per file: mean {statistics.mean(ratio):.3f}, sd {statistics.pstdev(ratio):.3f}, min {min(ratio):.2f}, max {max(ratio):.2f}')
# The law, pooled over the windows (NLL the mixture's for a model of modes), when eval gave it.
laws=[]
for l in open(sys.argv[1]):
    p=l.split()
    if len(p)<3: continue
    m=json.loads(re.search(r'MODEL=(.*)$',l).group(1))
    if m.get('nll'): laws.append((int(p[1]),m))
if laws:
    n=sum(w for w,_ in laws)
    for key in ('nll','coverage_1sigma','coverage_2sigma'):
        v=[sum(w*m[key][h] for w,m in laws)/n for h in range(5)]
        print(f'pooled {key} at 1-5 s: '+' / '.join(f'{x:.2f}' for x in v))
    for key in ('min_fde_m','manoeuvre_accuracy','brier_lateral'):
        if all(m.get(key) is not None for _,m in laws):
            print(f'pooled {key}: {sum(w*m[key] for w,m in laws)/n:.3f}')
