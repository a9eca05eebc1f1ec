#!/usr/bin/env python3
"""Decision rules studied on replayed candidates, without assessing again: reads JSON lines of
{"file", "replay": the --json object of `trajrisk replay --candidates`} (e.g. from
`REPLAY_ARGS=--candidates scripts/real_us101_replay_cv.sh`), checks that the default rule
(docs/risk.md, the decision) reproduces every recommendation of the replay, then prints the
contacts with the recorded futures of the fallback variants it replaces, and the reliability of
P(contact) split by where the touched vehicle was (ahead, or behind and alongside) and by
lateral behaviour (P(contact behind) is 1 - (1 - P) / (1 - P(ahead)), so a candidate certain to
touch a vehicle ahead has none and is left out of the behind rows).

    scripts/decision_study.py replay_cv.jsonl

Defaults as in `RiskConfig`: max_collision_probability 0.01, risk criterion "rise" within
admissible_rise 0.03, fallback_probability_margin 0.2, fallback_ranking "lane",
fallback_answerable_tolerance 0.02, other ties within 1e-3. The fallback variants: `margin` is
fallback_probability_margin (the pool within it of the lowest P(contact)); `answerable` is
fallback_ranking: the pool ranked by P(contact ahead) ("ahead") or, for a lane change, by
P(contact) with every vehicle ("lane": the followers in the target lane are the lane changer's
to yield to); `tied` is fallback_answerable_tolerance (0: the other ties' 1e-3); `lam` adds that
weight of the other contacts' probability to the ranking (not a configuration key: a variant
studied).
"""

import json
import math
import statistics
import sys

from replay_table import EDGES

LATERAL = {"keep": 0, "left": 1, "right": 2}
TIE = 1e-3


def load(path):
    scenes = []
    for line in open(path):
        row = json.loads(line)
        for s in row.get("replay", {}).get("scenes", []):
            if "candidates" not in s:
                sys.exit(f"{path}: {row['file']} was replayed without --candidates")
            s["file"] = row["file"]
            scenes.append(s)
    return scenes


def change(c, a_now):
    return (LATERAL[c["lateral"]], abs(c["accel_mps2"] - a_now), c["accel_mps2"])


def p_other(p, part):
    """P(contact with the vehicles outside `part`), the vehicles independent; None when `part`
    is certain (1 - p over 1 - part tells nothing then)."""
    return 1 - (1 - p) / (1 - part) if part < 1 - 1e-12 else None


def first_contact(c):
    t = c["first_contact_s"]
    return math.inf if t is None else t


def decide(cs, a_now, margin=0.2, answerable="lane", lam=0.0, tied=0.02):
    """The recommended candidate and whether it is admissible."""
    eligible = [c for c in cs if c["first_contact_s"] is None
                and c["collision_probability"] <= 0.01 + 1e-9]
    if eligible:
        best = min(c["risk_rise"] for c in eligible)
        admissible = [c for c in eligible if c["risk_rise"] <= best + 0.03 + 1e-6]
        return min(admissible, key=lambda c: change(c, a_now)), True

    def ans(c):
        if answerable == "lane" and c["lateral"] != "keep":
            return c["collision_probability"]
        return c["collision_probability_ahead"]

    def key(c):
        return ans(c) + lam * (p_other(c["collision_probability"], ans(c)) or 0.0)

    pool = list(cs)
    for value, slack in [(lambda c: c["collision_probability"], max(margin, TIE)),
                         (key, max(tied, TIE)), (lambda c: c["collision_probability"], TIE)]:
        low = min(value(c) for c in pool)
        pool = [c for c in pool if value(c) <= low + slack]
    latest = max(first_contact(c) for c in pool)
    pool = [c for c in pool if first_contact(c) >= latest - TIE]
    low = min(c["risk_rise"] for c in pool)
    pool = [c for c in pool if c["risk_rise"] <= low + TIE]
    return min(pool, key=lambda c: change(c, a_now)), False


def row(scenes, **rule):
    ahead = behind = fallback = 0
    changes = []
    for s in scenes:
        c, admissible = decide(s["candidates"], s["accel_now_mps2"], **rule)
        ahead += c["touches_ahead"]
        behind += c["touches_behind"]
        fallback += not admissible
        changes.append(abs(c["accel_mps2"] - s["accel_now_mps2"]))
    n = len(scenes)
    return (f"{ahead} ({100 * ahead / n:.1f} %) | {behind} ({100 * behind / n:.1f} %) | "
            f"{fallback} | {statistics.median(changes):.2f} m/s²")


def chosen_by_file(scenes):
    """Each file decided with the variant best on the other files (the lowest of ahead / 1 %
    and behind / 2 %): what choosing the variant would give on traffic it was not chosen on."""
    variants = [(a, m, lam, tied) for a in ["ahead", "lane"] for m in [0.0, 0.1, 0.2, 0.3]
                for lam in [0.0, 0.2, 1.0] for tied in [0.0, 0.02]]
    files = sorted({s["file"] for s in scenes})
    counts = {}
    for f in files:
        mine = [s for s in scenes if s["file"] == f]
        for v in variants:
            picks = [decide(s["candidates"], s["accel_now_mps2"], answerable=v[0], margin=v[1],
                            lam=v[2], tied=v[3])[0] for s in mine]
            counts[f, v] = (sum(c["touches_ahead"] for c in picks),
                            sum(c["touches_behind"] for c in picks))
    ahead = behind = 0
    chosen = []
    for f in files:
        n = sum(s["file"] != f for s in scenes)

        def score(v):
            a = sum(counts[g, v][0] for g in files if g != f)
            b = sum(counts[g, v][1] for g in files if g != f)
            return (max(a / (0.01 * n), b / (0.02 * n)), v)

        best = min(variants, key=score)
        chosen.append(best)
        ahead += counts[f, best][0]
        behind += counts[f, best][1]
    common = max(set(chosen), key=chosen.count)
    print(f"\nThe variant chosen by file: {ahead} touches ahead, {behind} behind "
          f"({common} chosen for {chosen.count(common)} of {len(files)} files)")


def main(path):
    scenes = load(path)
    same = 0
    for s in scenes:
        c, _ = decide(s["candidates"], s["accel_now_mps2"])
        same += (c["lateral"], c["accel_mps2"]) == (s["predicted"]["lateral"],
                                                    s["predicted"]["accel_mps2"])
    print(f"{len(scenes)} scenes; the default rule reproduces {same} of the replay's "
          "recommendations\n")
    print("| fallback ranking | margin | tied | lam | touches ahead | touches behind | "
          "nothing admissible | median abs(a_x change) |")
    print("|---|---|---|---|---|---|---|---|")
    for answerable in ["ahead", "lane"]:
        for margin in [0.0, 0.1, 0.2, 0.3]:
            for tied in [0.0, 0.02]:
                for lam in [0.0, 0.2, 1.0]:
                    r = row(scenes, margin=margin, answerable=answerable, lam=lam, tied=tied)
                    print(f"| {answerable} | {margin} | {tied} | {lam} | {r} |")
    chosen_by_file(scenes)
    print("\n| contact | candidates | predicted P | candidates | mean predicted | observed |")
    print("|---|---|---|---|---|---|")
    parts = [
        ("ahead", lambda c: c["collision_probability_ahead"], "touches_ahead"),
        ("behind", lambda c: p_other(c["collision_probability"],
                                     c["collision_probability_ahead"]), "touches_behind"),
    ]
    for name, p, touched in parts:
        for lateral in ["keep", "change"]:
            rows = [(p(c), c[touched]) for s in scenes for c in s["candidates"]
                    if p(c) is not None and (c["lateral"] == "keep") == (lateral == "keep")]
            for lo, hi, xs in reliability_bins(rows):
                if xs:
                    mean = sum(q for q, _ in xs) / len(xs)
                    obs = sum(t for _, t in xs) / len(xs)
                    print(f"| {name} | {lateral} | {lo:.3f} - {hi:.3f} | {len(xs)} | "
                          f"{mean:.3f} | {obs:.3f} |")


def reliability_bins(rows):
    """(p_min, p_max, rows inside) per bin of `trajrisk replay`'s reliability table (its upper
    edges, EDGES of replay_table.py): the first bin is [0, 0.001], the others (lo, hi], a
    probability within 1e-12 of an edge on it."""
    lo = 0.0
    for b, hi in enumerate(EDGES):
        yield lo, hi, [(q, t) for q, t in rows
                       if (b == 0 or q > lo + 1e-12) and q <= hi + 1e-12]
        lo = hi


if __name__ == "__main__":
    main(sys.argv[1])
