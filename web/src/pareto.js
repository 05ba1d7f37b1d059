// Pure helpers of the study page: fronts, per-design fronts, cluster colours. No DOM, no Plotly,
// so they can be tested in node (tests/browser/pareto.test.mjs).

/** True if an evaluation has both objectives (a feasible flight). */
export function hasObjectives(e) {
  return e.feasible && Number.isFinite(e.mse_total_m2) && Number.isFinite(e.energy_j);
}

/**
 * The non-dominated evaluations (both objectives minimised) among those with objectives,
 * by increasing MSE then E. Equal points are all kept (neither dominates the other).
 */
export function nonDominated(evals) {
  const pts = evals.filter(hasObjectives)
    .sort((a, b) => a.mse_total_m2 - b.mse_total_m2 || a.energy_j - b.energy_j);
  const out = [];
  let bestE = Infinity;
  for (const e of pts) {
    const last = out[out.length - 1];
    const same = last && last.mse_total_m2 === e.mse_total_m2 && last.energy_j === e.energy_j;
    if (e.energy_j < bestE || same) {
      out.push(e);
      bestE = Math.min(bestE, e.energy_j);
    }
  }
  return out;
}

/**
 * The paper's Fig. 4b: for each design with a point on the front, that design's own
 * non-dominated points (by increasing MSE). Returns [{design_id, cluster, points}], by the
 * front's order of first appearance.
 */
export function designFronts(evals, front) {
  const designs = [];
  for (const e of front) if (!designs.includes(e.design_id)) designs.push(e.design_id);
  return designs.map((id) => {
    const own = evals.filter((e) => e.design_id === id);
    return { design_id: id, cluster: own[0].cluster, points: nonDominated(own) };
  });
}

/** Evaluations of generations up to and including `g`. */
export function upToGeneration(evals, g) {
  return evals.filter((e) => e.generation <= g);
}

/** Colour of cluster `c` of `k` on the dashboard's hue ramp (violet → red), as `rgb(...)`. */
export function clusterColor(c, k) {
  const t = k > 1 ? c / (k - 1) : 0;
  return hslToRgb(270 * (1 - t), 0.75, 0.47);
}

/** The same ramp as a Plotly colorscale (for the colour bar and parcoords). */
export function clusterColorscale() {
  const stops = 10;
  return Array.from({ length: stops + 1 }, (_, i) => [i / stops, hslToRgb(270 * (1 - i / stops), 0.75, 0.47)]);
}

function hslToRgb(h, s, l) {
  const a = s * Math.min(l, 1 - l);
  const f = (n) => {
    const k = (n + h / 30) % 12;
    return Math.round(255 * (l - a * Math.max(-1, Math.min(k - 3, 9 - k, 1))));
  };
  return `rgb(${f(0)}, ${f(8)}, ${f(4)})`;
}
