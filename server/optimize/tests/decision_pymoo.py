"""pymoo 0.6.2's decision making on given fronts, for the cross-check in tests/decision.rs.

stdin: JSON [{"name", "F": [[f1, f2, ...], ...], "weights": [[w1, w2, ...], ...]}, ...]
stdout: JSON {name: {
    "knee": {"indices": [...] or null, "raised": message or null,
             "tradeoffs": [mu or null (NaN, inf)]},      # HighTradeoffPoints()(F)
    "pseudo_weights": [[...] with null for NaN],           # PseudoWeights(w).do(F, return_pseudo_weights=True)
    "pseudo_picks": [index per weights],                   # PseudoWeights(w).do(F)
    "asf": [[value or null per point] per weights],        # the getting-started guide's compromise
    "compromise": [index per weights]}}                    # programming: ASF().do(nF, 1 / w).argmin()
"""

import json
import math
import sys

try:
    import numpy as np
    import pymoo.mcdm.high_tradeoff as high_tradeoff
    from pymoo.decomposition.asf import ASF
    from pymoo.mcdm.high_tradeoff import HighTradeoffPoints
    from pymoo.mcdm.pseudo_weights import PseudoWeights
except ImportError as err:
    sys.exit(f"decision_pymoo.py: pymoo/numpy not importable ({err}); pip install pymoo==0.6.2")


def finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


# HighTradeoffPoints computes each point's trade-off (mu) and hands it to this function of its
# module; wrapping it records pymoo's own mu.
captured = []
_outliers = high_tradeoff.find_outliers_upper_tail


def _recording(mu):
    captured.append(mu.copy())
    return _outliers(mu)


high_tradeoff.find_outliers_upper_tail = _recording


def knee(F):
    captured.clear()
    try:
        found = HighTradeoffPoints()(F)
        raised = None
    except Exception as err:  # pymoo raises where no trade-off is finite
        found, raised = None, f"{type(err).__name__}: {err}"
    mu = captured[0] if captured else []
    return {
        "indices": None if found is None else sorted(int(i) for i in found),
        "raised": raised,
        "tradeoffs": [finite_or_none(m) for m in mu],
    }


def compromise(F, w):
    # pymoo's getting-started guide, part III: normalise by the front's ideal and nadir, then
    # the ASF with 1 / weights (pymoo's ASF divides by its weights).
    ideal, nadir = F.min(axis=0), F.max(axis=0)
    nF = (F - ideal) / (nadir - ideal)
    asf = np.atleast_1d(ASF().do(nF, 1 / w)).ravel()
    return [finite_or_none(a) for a in asf], int(asf.argmin())


def main():
    answer = {}
    with np.errstate(all="ignore"):
        for case in json.load(sys.stdin):
            F = np.array(case["F"], dtype=float)
            weights = [np.array(w, dtype=float) for w in case["weights"]]
            row = {"knee": knee(F), "pseudo_picks": [], "asf": [], "compromise": []}
            for w in weights:
                pick, pw = PseudoWeights(w).do(F, return_pseudo_weights=True)
                row["pseudo_picks"].append(int(pick))
                row["pseudo_weights"] = [[finite_or_none(v) for v in r] for r in pw]
                values, best = compromise(F, w)
                row["asf"].append(values)
                row["compromise"].append(best)
            answer[case["name"]] = row
    json.dump(answer, sys.stdout)


if __name__ == "__main__":
    main()
