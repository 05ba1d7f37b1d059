"""Generational vs steady-state studies: hypervolume vs evaluations and slot utilisation.

Usage: python3 scripts/compare-modes.py SLOTS NAME=STUDY.db [NAME=STUDY.db ...]   (study 1 of each)

Hypervolume: of each closed population (generation, or steady-state generation-equivalent: every
population-size integrations), recomputed with pymoo against one reference point common to all
runs: 1.1 x the worst feasible objectives over every evaluation of every run.
Utilisation: sum of flight wall times / (SLOTS x makespan), the makespan running from the start
of the first evaluation (its finish minus its wall time) to the last finish.
"""
import json, sqlite3, sys
from datetime import datetime

from pymoo.indicators.hv import HV

slots = int(sys.argv[1])
runs = [a.split("=", 1) for a in sys.argv[2:]]

def load(db):
    con = sqlite3.connect(db)
    rows = con.execute("SELECT id, mse_total_m2, energy_j, feasible, wall_s, finished_at "
                       "FROM evaluations WHERE study_id = 1 ORDER BY id").fetchall()
    gens = con.execute("SELECT generation, population_json FROM generations "
                       "WHERE study_id = 1 ORDER BY generation").fetchall()
    return rows, [(g, [m["evaluation_id"] for m in json.loads(p)]) for g, p in gens]

data = {name: load(db) for name, db in runs}
feasible = [(r[1], r[2]) for rows, _ in data.values() for r in rows if r[3]]
ref = [1.1 * max(p[0] for p in feasible), 1.1 * max(p[1] for p in feasible)]
hv = HV(ref_point=ref)
print(f"common reference point (MSE_total, E) = ({ref[0]:.6g}, {ref[1]:.6g})")
t = lambda s: datetime.fromisoformat(s.replace("Z", "+00:00")).timestamp()
for name, (rows, gens) in data.items():
    by_id = {r[0]: r for r in rows}
    pop = len(gens[0][1])
    curve = []
    for g, ids in gens:
        pts = [[by_id[i][1], by_id[i][2]] for i in ids if by_id[i][3]]
        curve.append(f"{pop * (g + 1)}: {hv(__import__('numpy').array(pts)) if pts else 0.0:.6g}")
    start = min(t(r[5]) - r[4] for r in rows)
    end = max(t(r[5]) for r in rows)
    busy = sum(r[4] for r in rows)
    print(f"{name}: {len(rows)} evaluations, makespan {end - start:.1f} s, "
          f"sum of flight times {busy:.1f} s, utilisation {100 * busy / (slots * (end - start)):.0f} % "
          f"of {slots} slots")
    print(f"  hypervolume after N evaluations: {', '.join(curve)}")
