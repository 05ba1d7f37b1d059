"""Generation-barrier cost from a real study's per-evaluation wall times.

Usage: python3 scripts/slurm-barrier.py STUDY.db [per_task_overhead_s]   (study 1 of the database)

For each generation, the evaluations (in index order) go to N workers: a free worker takes the
next one (rayon's pool and a Slurm array both start work in about this order). The generation
ends when its last evaluation does: its makespan M. Without the barrier the same work would take
sum/N. With Slurm, every array task of c evaluations also costs `overhead` seconds.

Steady-state (`study run --mode steady-state`): the initial population (generation 0) is
scheduled as above, then the remaining evaluations, in (generation, index) order, go one at a
time to whichever worker frees first, with no barrier (chunk 1: a child is bred and submitted
per freed slot). Steady-state breeds other children than the generational run, so the recorded
times stand in for theirs: the k-th child takes the k-th recorded offspring time.
"""
import heapq, sqlite3, sys

db = sys.argv[1]
overhead = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0
rows = sqlite3.connect(db).execute(
    "SELECT generation, idx, wall_s FROM evaluations ORDER BY generation, idx").fetchall()
gens = {}
for g, i, w in rows:
    gens.setdefault(g, []).append(w)

def makespan(tasks, n):
    free = [0.0] * n
    for t in tasks:
        heapq.heapreplace(free, free[0] + t)
    return max(free)

pop = max(len(v) for v in gens.values())
print(f"{len(rows)} evaluations in {len(gens)} generations (population {pop}); "
      f"wall per evaluation {min(w for *_, w in rows):.2f}-{max(w for *_, w in rows):.2f} s, "
      f"mean {sum(w for *_, w in rows)/len(rows):.2f} s")
print(f"{'mode':>12} {'workers':>7} {'chunk':>5} {'sum/N s':>9} {'makespan s':>10} {'barrier s':>9} {'idle %':>6} {'evals/s':>7}")
for n in (2, 8, pop):
    for c in ((1,) if overhead == 0 else (1, 2, 4)):
        ideal = total = 0.0
        for ws in gens.values():
            tasks = [sum(ws[k:k + c]) + overhead for k in range(0, len(ws), c)]
            ideal += sum(ws) / n
            total += makespan(tasks, n)
        busy = sum(w for *_, w in rows)
        print(f"{'generational':>12} {n:>7} {c:>5} {ideal:>9.1f} {total:>10.1f} {total - ideal:>9.1f} "
              f"{100 * (1 - busy / (n * total)):>6.1f} {len(rows) / total:>7.2f}")
    # Steady-state: the initial population behind its barrier, then no barrier at all.
    busy = sum(w for *_, w in rows)
    ideal = busy / n
    first = min(gens)
    start = makespan([w + overhead for w in gens[first]], n)
    free = [start] * n
    for g in sorted(gens):
        if g == first:
            continue
        for w in gens[g]:
            heapq.heapreplace(free, free[0] + w + overhead)
    total = max(free)
    print(f"{'steady-state':>12} {n:>7} {1:>5} {ideal:>9.1f} {total:>10.1f} {total - ideal:>9.1f} "
          f"{100 * (1 - busy / (n * total)):>6.1f} {len(rows) / total:>7.2f}")
