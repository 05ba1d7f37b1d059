#!/usr/bin/env python3
"""Plant × controller fidelity report (docs/flight.md, "Flight fidelity"): batch files and their summary.

    python3 scripts/fidelity-report.py batch DIR CHECKPOINT
        reads DIR/clusters.json (`jetcodesign designs run --count 5000 --k 100 --seed 1
        --out-dir DIR`) and writes DIR/<track>-<plant>-<mpc>.json: the nominal design and the
        representatives, default weights, for the four plant × controller combinations on
        `short` and `gates`.
    python3 scripts/fidelity-report.py summary RESULTS.json[=BATCH_WALL_S]...
        one Markdown table row per results file (`jetcodesign evaluate --batch B --out R`);
        BATCH_WALL_S, the wall time of the batch as measured outside (e.g. `time`), fills the
        "batch wall" column ("–" without it).
"""

import json
import os
import statistics
import sys

COMBOS = [("polynomial", "attitude"), ("polynomial", "lab"), ("lab-nn", "attitude"), ("lab-nn", "lab")]
TRACKS = ["short", "gates"]


def batch(out_dir, checkpoint):
    clusters = json.load(open(os.path.join(out_dir, "clusters.json")))["clusters"]
    designs = [("nominal", "nominal")] + [
        (f"rep-{c['representative_id']}", {"id": c["representative_id"], "params": c["representative"]})
        for c in clusters
    ]
    for track in TRACKS:
        for plant, mpc in COMBOS:
            settings = {"jet_plant": plant, "mpc_model": mpc}
            if plant == "lab-nn":
                settings["jet_nn"] = os.path.abspath(checkpoint)
            requests = [{"label": label, "design": d, "track": track, "settings": settings}
                        for label, d in designs]
            path = os.path.join(out_dir, f"{track}-{plant}-{mpc}.json")
            json.dump(requests, open(path, "w"))
            print(path, len(requests))


def fmt(x, digits=4):
    return "–" if x is None else f"{x:.{digits}g}"


def summary(paths):
    print("| track | plant × MPC | nominal MSE_total / E | feasible reps | median MSE_total | worst MSE_total "
          "| median E | worst E | QP failures | Σ flight wall_s | batch wall | E shift 0.05 s: median / max "
          "| E at 1 ms vs E |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for arg in paths:
        path, _, wall = arg.partition("=")
        batch_wall = f"{float(wall):.0f} s" if wall else "–"
        res = json.load(open(path))["results"]
        nominal = next(r for r in res if r.get("label") == "nominal")
        reps = [r for r in res if r.get("label") != "nominal"]
        s = res[0]["settings"]
        combo = f"{s.get('jet_plant', 'polynomial')} × {s.get('mpc_model', 'attitude')}"
        ok = [r for r in reps if r["diagnostics"] and r["diagnostics"]["feasible"]]
        mse = sorted(r["objectives"]["mse_total_m2"] for r in ok)
        e = sorted(r["objectives"]["energy_j"] for r in ok)
        qp = sum(r["diagnostics"]["qp_failures"] for r in res if r["diagnostics"])
        cpu = sum(r["diagnostics"]["wall_s"] for r in res if r["diagnostics"])
        shift = [abs(r["diagnostics"]["energy_shifted_j"] - r["objectives"]["energy_j"]) / r["objectives"]["energy_j"]
                 for r in ok if r["diagnostics"].get("energy_shifted_j")]
        fine = [r["diagnostics"]["energy_physics_rate_j"] / r["objectives"]["energy_j"] for r in ok]
        nd = nominal["diagnostics"]
        if nd and nd["feasible"]:
            nom = f"{fmt(nominal['objectives']['mse_total_m2'])} m² / {nominal['objectives']['energy_j']:.0f} J"
        else:
            nom = "fails: " + (nd["failure_reason"] if nd else nominal.get("error", "?"))
        print(f"| {res[0]['track']} | {combo} | {nom} | {len(ok)} / {len(reps)} "
              f"| {fmt(statistics.median(mse)) if mse else '–'} | {fmt(mse[-1]) if mse else '–'} "
              f"| {statistics.median(e):.0f} | {e[-1]:.0f} | {qp} | {cpu:.0f} s | {batch_wall} "
              f"| {100 * statistics.median(shift):.2f} % / {100 * max(shift):.2f} % "
              f"| {statistics.median(fine):.4f} |" if ok else
              f"| {res[0]['track']} | {combo} | {nom} | 0 / {len(reps)} | – | – | – | – | {qp} | {cpu:.0f} s "
              f"| {batch_wall} | – | – |")
        if ok:
            spread = statistics.pstdev(e)
            print(f"<!-- {path}: E across designs: std {spread:.1f} J, IQR "
                  f"{statistics.quantiles(e, n=4)[2] - statistics.quantiles(e, n=4)[0]:.1f} J; "
                  f"median |E shift| {statistics.median([abs(r['diagnostics']['energy_shifted_j'] - r['objectives']['energy_j']) for r in ok]):.1f} J -->")


if __name__ == "__main__":
    if sys.argv[1:2] == ["batch"] and len(sys.argv) == 4:
        batch(sys.argv[2], sys.argv[3])
    elif sys.argv[1:2] == ["summary"]:
        summary(sys.argv[2:])
    else:
        sys.exit(__doc__)
