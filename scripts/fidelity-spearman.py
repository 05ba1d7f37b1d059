#!/usr/bin/env python3
"""Do the plant x controller combinations agree on which bodies are good? (docs/flight.md, "Flight fidelity")

    python3 scripts/fidelity-spearman.py LABEL=EXPORT.json LABEL=EXPORT.json ...

Each EXPORT.json is `jetcodesign study export ID --format json` of one small NSGA-II study of a
combination (same preset, seed and track, so the same representatives). Per study, every
representative design that flew feasibly at least once gets its best (lowest) MSE_total and its
best (lowest) E over its feasible evaluations; the weights differ between evaluations, so this is
"how good can this body be made", not one flight. For every pair of studies, the designs feasible
in both are ranked by each objective and compared with Spearman's rank correlation (scipy); n is
how many designs the pair shares. Evaluations stopped by exact pruning have no objectives and
count as not flown. Prints a Markdown table, one row per pair.
"""

import itertools
import json
import sys

from scipy.stats import spearmanr


def best_per_design(path):
    """design_id -> (best MSE_total, best E) over the study's feasible evaluations."""
    best = {}
    for e in json.load(open(path)):
        if not e["feasible"] or e["mse_total_m2"] is None or e["energy_j"] is None:
            continue
        mse, energy = best.get(e["design_id"], (float("inf"), float("inf")))
        best[e["design_id"]] = (min(mse, e["mse_total_m2"]), min(energy, e["energy_j"]))
    return best


def correlation(xs, ys):
    """Spearman's rho and its p-value, or None when it is undefined (fewer than 3 designs, or
    one side all ties)."""
    if len(xs) < 3 or len(set(xs)) < 2 or len(set(ys)) < 2:
        return None
    r = spearmanr(xs, ys)
    return r.statistic, r.pvalue


def cell(result):
    return "–" if result is None else f"{result[0]:+.3f} (p {result[1]:.2g})"


def main(args):
    if len(args) < 2 or any("=" not in a for a in args):
        sys.exit(__doc__)
    studies = [(label, best_per_design(path)) for label, path in (a.split("=", 1) for a in args)]
    for label, best in studies:
        print(f"<!-- {label}: {len(best)} representatives flown feasibly -->")
    print("| combination A | combination B | designs feasible in both (n) "
          "| Spearman ρ of best MSE_total | Spearman ρ of best E |")
    print("| --- | --- | --- | --- | --- |")
    for (la, a), (lb, b) in itertools.combinations(studies, 2):
        empty = [label for label, best in ((la, a), (lb, b)) if not best]
        if empty:
            note = "no feasible design in " + " and ".join(empty)
            print(f"| {la} | {lb} | 0 ({note}) | – | – |")
            continue
        common = sorted(set(a) & set(b))
        mse = correlation([a[d][0] for d in common], [b[d][0] for d in common])
        energy = correlation([a[d][1] for d in common], [b[d][1] for d in common])
        print(f"| {la} | {lb} | {len(common)} | {cell(mse)} | {cell(energy)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
