"""Independent computations for tests/it/cli_compare.rs, fed JSON on stdin, printing JSON.

mode "mannwhitney": {"samples": [[x, y], ...]} -> [{"u", "p"}] from scipy.stats.mannwhitneyu
(alternative="two-sided", the default method="auto").
mode "hypervolume": {"studies": {id: [evaluation, ...]}, "counts": [n, ...], "scale": 1.1} ->
{"reference": [r0, r1], "final": {id: hv}, "at": {id: [hv at each count]}}: the reference point is
scale x the pointwise max of every feasible, non-pruned (MSE_total, E), and each hypervolume the
pymoo HV indicator of the feasible points (pymoo filters dominated points itself).
"""
import json
import sys

import numpy as np


def mannwhitney(data):
    from scipy.stats import mannwhitneyu
    out = []
    for x, y in data["samples"]:
        r = mannwhitneyu(x, y, alternative="two-sided")
        out.append({"u": float(r.statistic), "p": float(r.pvalue)})
    return out


def feasible(evaluations):
    pts = [
        (e["mse_total_m2"], e["energy_j"])
        for e in evaluations
        if e["feasible"] and e["pruned"] is None and e["mse_total_m2"] is not None
    ]
    return np.array(pts, dtype=float).reshape(-1, 2)


def hypervolume(points, reference):
    from pymoo.indicators.hv import HV
    inside = points[(points[:, 0] < reference[0]) & (points[:, 1] < reference[1])]
    if len(inside) == 0:
        return 0.0
    return float(HV(ref_point=np.asarray(reference))(inside))


def hypervolumes(data):
    studies = data["studies"]
    everything = np.vstack([feasible(ev) for ev in studies.values()])
    reference = everything.max(axis=0) * data["scale"]
    final = {sid: hypervolume(feasible(ev), reference) for sid, ev in studies.items()}
    at = {
        sid: [hypervolume(feasible(ev[:n]), reference) for n in data["counts"]]
        for sid, ev in studies.items()
    }
    return {"reference": reference.tolist(), "final": final, "at": at}


if __name__ == "__main__":
    mode = sys.argv[1]
    data = json.load(sys.stdin)
    print(json.dumps(mannwhitney(data) if mode == "mannwhitney" else hypervolumes(data)))
