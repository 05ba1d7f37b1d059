"""Independent reference for a study's cluster spreads and sensitivity reading (NumPy).

Usage: python3 cluster_spread.py DESIGNS.json CLUSTERS.json
Reads the designs (`jetcodesign designs generate`) and only the cluster memberships of
`jetcodesign designs cluster` (member ids per cluster index), recomputes every statistic from
the raw parameter values and prints
{"spreads": [[{name, mean, std, min, max}, ...] per cluster], "sensitivity": [...]}.
"""
import json
import sys

import numpy as np

NAMES = ["jet_angle_deg", "jet_offset_mm", "jet_height_mm", "forearm_mm",
         "shoulder_mm", "hip_mm", "ankle_mm", "foot_mm"]

designs = json.load(open(sys.argv[1]))["designs"]
clusters = json.load(open(sys.argv[2]))["clusters"]
by_id = {d["id"]: np.array([d[n] for n in NAMES], dtype=np.float64) for d in designs}
X = np.stack([by_id[d["id"]] for d in designs])

spreads = []
within = np.zeros(len(NAMES))
sizes = []
for c in sorted(clusters, key=lambda c: c["index"]):
    M = np.stack([by_id[i] for i in c["members"]])
    sizes.append(len(M))
    std = M.std(axis=0, ddof=0)
    within += len(M) * std
    spreads.append([
        {"name": n, "mean": float(M[:, p].mean()), "std": float(std[p]),
         "min": float(M[:, p].min()), "max": float(M[:, p].max())}
        for p, n in enumerate(NAMES)
    ])
assert sum(sizes) == len(X), "the clusters partition the design set"
within /= len(X)
rng = X.max(axis=0) - X.min(axis=0)
total = X.std(axis=0, ddof=0)
rows = [
    {"parameter": n, "range": float(rng[p]), "within_cluster_std": float(within[p]),
     "total_std": float(total[p]),
     "within_cluster_std_over_range": float(within[p] / rng[p]) if rng[p] > 0 else None,
     "total_std_over_range": float(total[p] / rng[p]) if rng[p] > 0 else None}
    for p, n in enumerate(NAMES)
]
# Largest within-cluster std / range first; a stable sort keeps Table III order on ties.
order = sorted(range(len(rows)), key=lambda p: -(rows[p]["within_cluster_std_over_range"]
                                                 if rows[p]["within_cluster_std_over_range"] is not None else -1.0))
sensitivity = [dict(rows[p], rank=i + 1) for i, p in enumerate(order)]
print(json.dumps({"spreads": spreads, "sensitivity": sensitivity}))
