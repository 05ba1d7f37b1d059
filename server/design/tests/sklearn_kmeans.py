"""Independent K-means reference for jc-design's clustering test.

Reads a JSON file {"points": [[...8 normalised values...], ...], "k": K, "seed": S,
"labels": [...]} and prints {"sklearn_inertia": ..., "labels_inertia": ...}:
scikit-learn's best inertia over n_init=10 k-means++ restarts, and the within-cluster sum of
squares of the given labels about their own means (recomputed here with numpy).
"""

import json
import sys

try:
    import numpy as np
    from sklearn.cluster import KMeans
except ImportError as e:  # the Rust test turns a non-zero exit into a clear failure
    sys.exit(f"scikit-learn/numpy missing ({e}); install tests/requirements.txt")

with open(sys.argv[1]) as f:
    data = json.load(f)
x = np.asarray(data["points"], dtype=float)
k = int(data["k"])
km = KMeans(n_clusters=k, init="k-means++", n_init=10, random_state=int(data["seed"]),
            algorithm="lloyd", max_iter=300, tol=1e-4).fit(x)

labels = np.asarray(data["labels"], dtype=int)
wcss = 0.0
for j in np.unique(labels):
    members = x[labels == j]
    wcss += float(((members - members.mean(axis=0)) ** 2).sum())

print(json.dumps({"sklearn_inertia": float(km.inertia_), "labels_inertia": wcss}))
