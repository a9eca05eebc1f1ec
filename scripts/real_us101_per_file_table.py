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
