"""Evaluate ZDT problems with pymoo for the cross-check in tests/it/problems.rs.

stdin: JSON {"zdt1": [[x...], ...], ...}; stdout: JSON {"zdt1": [[f1, f2], ...], ...}.
"""

import json
import sys

try:
    import numpy as np
    from pymoo.problems import get_problem
except ImportError as err:
    sys.exit(f"zdt_pymoo.py: pymoo/numpy not importable ({err}); pip install pymoo==0.6.2")

request = json.load(sys.stdin)
answer = {}
for name, xs in request.items():
    answer[name] = get_problem(name).evaluate(np.array(xs, dtype=float)).tolist()
json.dump(answer, sys.stdout)
