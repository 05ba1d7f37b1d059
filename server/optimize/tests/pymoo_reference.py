"""Reproduce the pymoo NSGA-II reference numbers of docs/optimization.md.

Runs pymoo's default NSGA-II (population 100, 200 generations) on ZDT1-4 and ZDT6 for
several seeds and prints, per problem, the median IGD against pymoo's own 100-point
front, the median IGD against a dense 2000-point front (the one the Rust suite uses)
and the median hypervolume w.r.t. (1.1, 1.1) of the final non-dominated set.

Usage: python3 tests/pymoo_reference.py [n_seeds]   (default 10 seeds, about 10 s per problem)
"""

import sys

import numpy as np

try:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.indicators.hv import HV
    from pymoo.indicators.igd import IGD
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting
except ImportError as err:  # the numbers cannot be reproduced without pymoo
    sys.exit(f"pymoo_reference.py: pymoo is not importable ({err}); pip install pymoo==0.6.2")


def dense_front(name, n=2000):
    """Dense analytic Pareto front, the same construction as problems.rs."""
    if name == "zdt3":
        f1 = np.linspace(0.0, 1.0, 20 * n)
        f2 = 1 - np.sqrt(f1) - f1 * np.sin(10 * np.pi * f1)
        pts = np.column_stack([f1, f2])
        keep = NonDominatedSorting().do(pts, only_non_dominated_front=True)
        return pts[np.sort(keep)]
    if name == "zdt6":
        f1 = np.linspace(0.2807753191, 1.0, n)
    else:
        f1 = np.linspace(0.0, 1.0, n)
    f2 = 1 - f1**2 if name in ("zdt2", "zdt6") else 1 - np.sqrt(f1)
    return np.column_stack([f1, f2])


def main():
    n_seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    hv = HV(ref_point=np.array([1.1, 1.1]))
    for name in ("zdt1", "zdt2", "zdt3", "zdt4", "zdt6"):
        problem = get_problem(name)
        igd_pymoo = IGD(problem.pareto_front())
        igd_dense = IGD(dense_front(name))
        rows = []
        for seed in range(1, n_seeds + 1):
            res = minimize(problem, NSGA2(pop_size=100), ("n_gen", 200), seed=seed, verbose=False)
            F = res.pop.get("F")
            F = F[NonDominatedSorting().do(F, only_non_dominated_front=True)]
            rows.append((igd_pymoo(F), igd_dense(F), hv(F)))
        rows = np.array(rows)
        med = np.median(rows, axis=0)
        print(
            f"{name}: IGD(100-pt) median {med[0]:.5f} [{rows[:, 0].min():.5f}, {rows[:, 0].max():.5f}]"
            f"  IGD(dense) median {med[1]:.5f}  HV median {med[2]:.4f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
