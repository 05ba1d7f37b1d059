"""Independent reference for `jetcodesign survey show --json`: reads the report's flights and
representatives (JSON on stdin) and recomputes every statistic with NumPy — the within-cluster
variance fraction by explicit group sums, the per-cluster spreads, and the standardised regression
coefficients with R^2 from numpy.linalg.lstsq on the standardised data. Prints JSON."""

import json
import sys

import numpy as np

RESPONSES = ["mse_total_m2", "energy_j", "log10_mse_total_m2", "log10_energy_j"]

report = json.load(sys.stdin)
flights = [f for f in report["flights"] if f["objectives"] is not None]
obj = np.array([f["objectives"] for f in flights], dtype=float)
groups = np.array([f["cluster"] for f in flights])
params = np.array([f["params"] for f in flights], dtype=float)
responses = [obj[:, 0], obj[:, 1], np.log10(obj[:, 0]), np.log10(obj[:, 1])]

out = {"feasible": len(flights), "variance": {}, "main_effects": {}, "clusters": []}
for name, y in zip(RESPONSES, responses):
    total = np.sum((y - y.mean()) ** 2)
    within = sum(np.sum((y[groups == g] - y[groups == g].mean()) ** 2) for g in np.unique(groups))
    out["variance"][name] = within / total
    # SRC: standardise (population std) and solve the least-squares problem with lstsq.
    keep = params.std(axis=0) > 0
    zx = (params[:, keep] - params[:, keep].mean(axis=0)) / params[:, keep].std(axis=0)
    zy = (y - y.mean()) / y.std()
    beta, _, rank, _ = np.linalg.lstsq(zx, zy, rcond=None)
    resid = zy - zx @ beta
    r2 = 1.0 - np.sum(resid**2) / np.sum(zy**2)
    coefficients = [None] * params.shape[1]
    for j, b in zip(np.flatnonzero(keep), beta):
        coefficients[j] = float(b)
    out["main_effects"][name] = {"n": len(y), "r_squared": float(r2), "src": coefficients, "rank": int(rank)}

by_design = {f["design_id"]: f for f in report["flights"]}
for c in report["statistics"]["clusters"]:
    members = obj[groups == c["cluster"]]
    rep = by_design.get(c["representative_id"])
    entry = {"cluster": c["cluster"], "feasible": int(len(members)), "objectives": []}
    for k in range(2):
        v = members[:, k]
        r = None if rep is None or rep["objectives"] is None else rep["objectives"][k]
        entry["objectives"].append({
            "representative": r,
            "mean": float(v.mean()) if len(v) else None,
            "std": float(v.std()) if len(v) else None,
            "min": float(v.min()) if len(v) else None,
            "max": float(v.max()) if len(v) else None,
            "mad": float(np.mean(np.abs(v - r))) if len(v) and r is not None else None,
        })
    out["clusters"].append(entry)
print(json.dumps(out))
