#!/usr/bin/env python3
"""Tables of scripts/highd_sim_loo.sh's JSON lines: per held-out recording and configuration,
RMSE at 5 s against constant velocity, minimum FDE against CV's FDE, NLL and coverage per
horizon, and the modes' figures.

    python3 scripts/loo_table.py loo.jsonl
"""
import json
import os
import sys


def fmt(v, d=3):
    return "-" if v is None else f"{v:.{d}f}"


def main(path):
    rows = [json.loads(line) for line in open(path) if line.strip()]
    print("| held out | config | windows | RMSE 5 s | / CV | FDE | min FDE / CV FDE | NLL 1-5 s | 1-σ coverage | 2-σ coverage | accuracy | Brier |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        e, cv = r["eval"], r["cv"]
        name = os.path.basename(r["config"]).removesuffix(".toml")
        min_fde = e.get("min_fde_m")
        print(
            f"| {r['held_out']} | {name} | {e['samples']} | {fmt(e['rmse_m'][-1])} | "
            f"{fmt(e['rmse_m'][-1] / cv['rmse_m'][-1], 2)} | {fmt(e['fde_m'])} | "
            f"{fmt(min_fde / cv['fde_m'] if min_fde is not None else None, 2)} | "
            f"{' / '.join(fmt(v, 2) for v in e['nll'])} | "
            f"{' / '.join(fmt(v, 2) for v in e['coverage_1sigma'])} | "
            f"{' / '.join(fmt(v, 2) for v in e['coverage_2sigma'])} | "
            f"{fmt(e.get('manoeuvre_accuracy'))} | {fmt(e.get('brier_lateral'))} |"
        )


if __name__ == "__main__":
    main(sys.argv[1])
