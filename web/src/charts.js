// Plotly figures of the study page. Each function takes plain data and returns {data, layout},
// drawn with Plotly.react (window.Plotly from static/vendor/plotly.min.js).
import { esc, fmtNum } from './api.js';
import { clusterColor, clusterColorscale, hasObjectives } from './pareto.js';

export const PLOT_CONFIG = { responsive: true, displaylogo: false, modeBarButtonsToRemove: ['select2d', 'lasso2d'] };
/** The Pareto view keeps the box select: a box sets the page's objective ranges (web/src/filter.js). */
export const PARETO_CONFIG = { ...PLOT_CONFIG, modeBarButtonsToRemove: ['lasso2d'] };

const FONT = { family: 'system-ui, -apple-system, "Segoe UI", Roboto, Arial, sans-serif', size: 12, color: '#1f2933' };
const FRONT_COLOR = '#111827';
const PRUNED_COLOR = '#9ca3af';

function baseLayout(extra) {
  return {
    font: FONT,
    margin: { l: 64, r: 20, t: 10, b: 48 },
    paper_bgcolor: '#fff',
    plot_bgcolor: '#fff',
    hovermode: 'closest',
    showlegend: false,
    ...extra,
  };
}

/** Hover text of one evaluation: design, cluster, weights, objectives (or failure). */
export function hoverText(e, weightNames) {
  const w = weightNames.map((n) => `${n} ${fmtNum(e.weights[n], 3)}`);
  const lines = [
    `<b>eval ${e.evaluation_id}</b> · gen ${e.generation}`,
    `design ${e.design_id} · cluster ${e.cluster}`,
    `${w.slice(0, 4).join(' · ')}`,
    `${w.slice(4).join(' · ')}`,
  ];
  if (hasObjectives(e)) {
    lines.push(`MSE ${fmtNum(e.mse_total_m2)} m² · E ${fmtNum(e.energy_j)} J`);
    const r = e.scenario_range;
    if (r?.mse_total_m2 && r?.energy_j) {
      lines.push(`over ${r.flown + r.failed} scenarios: MSE ${fmtNum(r.mse_total_m2[0])}–${fmtNum(r.mse_total_m2[1])}`
        + ` · E ${fmtNum(r.energy_j[0])}–${fmtNum(r.energy_j[1])}${r.failed ? ` · ${r.failed} failed` : ''}`);
    }
  } else if (e.pruned) {
    lines.push(`<b>pruned</b> after ${fmtNum(e.pruned.flown_s, 3)} s: could not survive selection`);
    lines.push(`MSE ≥ ${fmtNum(e.pruned.mse_total_m2)} m² · E ≥ ${fmtNum(e.pruned.energy_j)} J`);
  } else {
    lines.push(`<b>infeasible</b>: ${esc(e.failure_reason ?? 'no reason recorded')}`);
    lines.push(`violation ${fmtNum(e.violation)}`);
  }
  return lines.join('<br>');
}

/**
 * The whiskers of a robust study's points: for each evaluation of `evals` with a scenario range,
 * a horizontal segment over its MSE_total min–max at its E and a vertical one over its E
 * min–max at its MSE_total (the scenarios that flew; the point is the study's statistic). One
 * trace, segments split by nulls, each vertex's customdata the evaluation id; empty for a
 * nominal study, so the figure keeps its traces.
 */
export function whiskerTrace(evals, name, color, width) {
  const x = [];
  const y = [];
  const ids = [];
  for (const e of evals) {
    const r = e.scenario_range;
    if (!r?.mse_total_m2 || !r?.energy_j) continue;
    x.push(r.mse_total_m2[0], r.mse_total_m2[1], null, e.mse_total_m2, e.mse_total_m2, null);
    y.push(e.energy_j, e.energy_j, null, r.energy_j[0], r.energy_j[1], null);
    ids.push(e.evaluation_id, e.evaluation_id, null, e.evaluation_id, e.evaluation_id, null);
  }
  return {
    type: 'scatter', mode: 'lines', name, meta: name, x, y, customdata: ids,
    line: { color, width }, hoverinfo: 'skip', showlegend: false,
  };
}

/**
 * The Pareto view: feasible flights coloured by cluster, the front as a line, pruned flights
 * hollow grey at their lower bounds (never on the front), infeasible flights hollow in a strip
 * below (x = violation, y = cluster), the selection, the pinned and the hovered point. `frontName`
 * says which front is drawn (the filtered rows' own under a filter); `visibleIds`, when given,
 * keeps only the pick marks of those evaluations.
 */
export function paretoFigure({
  evals, front, k, weightNames, logAxes, selectedId, pinnedId, hoverId = null, picks, frontName = 'on the front',
  visibleIds = null,
}) {
  const feasible = evals.filter(hasObjectives);
  const pruned = evals.filter((e) => !hasObjectives(e) && e.pruned);
  const infeasible = evals.filter((e) => !hasObjectives(e) && !e.pruned);
  const cmax = Math.max(1, k - 1);
  const marker = (list, extra) => ({
    color: list.map((e) => e.cluster),
    cmin: 0,
    cmax,
    colorscale: clusterColorscale(),
    ...extra,
  });
  const byId = new Map(evals.map((e) => [e.evaluation_id, e]));
  const mark = (id, name, symbol, color) => {
    const e = byId.get(id);
    if (!e) return null;
    const onStrip = !hasObjectives(e) && !e.pruned;
    const [x, y] = onStrip ? [e.violation, e.cluster]
      : e.pruned ? [e.pruned.mse_total_m2, e.pruned.energy_j] : [e.mse_total_m2, e.energy_j];
    return {
      type: 'scatter', mode: 'markers', name,
      x: [x], y: [y],
      xaxis: onStrip ? 'x2' : 'x', yaxis: onStrip ? 'y2' : 'y',
      customdata: [id], hoverinfo: 'skip',
      // Open symbols are stroked with marker.color.
      marker: { symbol, size: 20, color, line: { width: 3 } },
    };
  };
  const data = [
    {
      type: 'scatter', mode: 'markers', name: 'feasible flights',
      x: feasible.map((e) => e.mse_total_m2), y: feasible.map((e) => e.energy_j),
      customdata: feasible.map((e) => e.evaluation_id),
      text: feasible.map((e) => hoverText(e, weightNames)),
      hovertemplate: '%{text}<extra></extra>',
      marker: marker(feasible, {
        size: 8, opacity: 0.85, line: { color: 'rgba(255,255,255,0.7)', width: 0.5 },
        showscale: true,
        colorbar: { title: { text: 'cluster', side: 'right' }, thickness: 12, len: 0.75, y: 0.6 },
      }),
    },
    {
      type: 'scatter', mode: 'lines+markers', name: 'front',
      x: front.map((e) => e.mse_total_m2), y: front.map((e) => e.energy_j),
      customdata: front.map((e) => e.evaluation_id),
      text: front.map((e) => hoverText(e, weightNames)),
      hovertemplate: `<b>${esc(frontName)}</b><br>%{text}<extra></extra>`,
      line: { color: FRONT_COLOR, width: 2.5, shape: 'hv' },
      marker: { size: 11, symbol: 'circle-open', color: FRONT_COLOR, line: { width: 2 } },
    },
    {
      type: 'scatter', mode: 'markers', name: 'infeasible flights', xaxis: 'x2', yaxis: 'y2',
      x: infeasible.map((e) => e.violation), y: infeasible.map((e) => e.cluster),
      customdata: infeasible.map((e) => e.evaluation_id),
      text: infeasible.map((e) => hoverText(e, weightNames)),
      hovertemplate: '%{text}<extra></extra>',
      marker: marker(infeasible, {
        symbol: 'circle-open', size: 9, line: { width: 1.8, color: infeasible.map((e) => clusterColor(e.cluster, k)) },
      }),
    },
    {
      // After the infeasible strip, so traces 0–2 keep their places (the browser test reads them).
      type: 'scatter', mode: 'markers', name: 'pruned flights (lower bounds)',
      x: pruned.map((e) => e.pruned.mse_total_m2), y: pruned.map((e) => e.pruned.energy_j),
      customdata: pruned.map((e) => e.evaluation_id),
      text: pruned.map((e) => hoverText(e, weightNames)),
      hovertemplate: '%{text}<extra></extra>',
      marker: { symbol: 'circle-open', size: 8, color: PRUNED_COLOR, line: { width: 1.5 } },
    },
    // A robust study's min–max over its scenarios, and the selected point's in its colour.
    whiskerTrace(feasible, 'scenario range', 'rgba(55, 65, 81, 0.45)', 1.2),
    whiskerTrace(feasible.filter((e) => e.evaluation_id === selectedId), 'selected scenario range', '#dc2626', 2),
  ];
  data.push(...pickTraces(picks, visibleIds));
  const pinned = mark(pinnedId, 'pinned', 'diamond-open', '#f59e0b');
  const selected = mark(selectedId, 'selected', 'circle-open', '#dc2626');
  const hovered = mark(hoverId, 'hovered', 'circle-open', '#0ea5e9');
  if (pinned) data.push(pinned);
  if (selected) data.push(selected);
  if (hovered) data.push(hovered);
  const type = logAxes ? 'log' : 'linear';
  const layout = baseLayout({
    margin: { l: 72, r: 20, t: 10, b: 46 },
    xaxis: { title: { text: 'tracking error MSE_total [m²]' }, type, domain: [0, 1], anchor: 'y', automargin: true },
    yaxis: { title: { text: 'energy E [J]' }, type, domain: [0.27, 1], automargin: true },
    xaxis2: {
      title: { text: infeasible.length ? 'infeasible flights: constraint violation' : 'no infeasible flights' },
      domain: [0, 1], anchor: 'y2', automargin: true, zeroline: false,
    },
    yaxis2: { title: { text: 'cluster' }, domain: [0, 0.13], range: [-0.5, cmax + 0.5], automargin: true },
    uirevision: `pareto-${type}`,
    // A box select becomes the filter and the plot redraws the filtered rows: no box lingers.
    selections: [],
  });
  if (feasible.length === 0) {
    layout.annotations = [{
      text: evals.length ? 'no feasible flight yet' : 'waiting for the first evaluations…',
      xref: 'paper', yref: 'paper', x: 0.5, y: 0.62, showarrow: false, font: { size: 14, color: '#6b7280' },
    }];
  }
  return { data, layout };
}

/**
 * The decision marks of the Pareto view, from the server's pick reports (see picks.js): the
 * knees, the compromise point and the pseudo-weights pick for the slider's weights. Always the
 * same three traces (empty when there is nothing to mark), so the figure keeps its layout.
 */
export function pickTraces(picks, visibleIds = null) {
  const trace = (name, report, symbol, color, what) => {
    const rows = picks ? report.front.filter((p) => p.picked && (!visibleIds || visibleIds.has(p.evaluation_id))) : [];
    return {
      type: 'scatter', mode: 'markers', name,
      x: rows.map((p) => p.mse_total_m2), y: rows.map((p) => p.energy_j),
      customdata: rows.map((p) => p.evaluation_id),
      text: rows.map((p) => `<b>${what(p)}</b><br>eval ${p.evaluation_id} · design ${p.design_id}`
        + `<br>pseudo-weights MSE ${fmtNum(p.pseudo_weights[0], 3)} · E ${fmtNum(p.pseudo_weights[1], 3)}`),
      hovertemplate: '%{text}<extra></extra>',
      marker: { symbol, size: 18, color, line: { width: 2.5, color } },
      // The weights these marks were picked with (the browser test waits on it).
      meta: picks?.weights ?? null,
    };
  };
  const w = picks?.compromise?.weights;
  const weights = w ? `weights ${fmtNum(w[0], 2)} / ${fmtNum(w[1], 2)}` : '';
  return [
    trace('knee', picks?.knee, 'star-open', '#b45309', (p) => `knee (trade-off ${fmtNum(p.tradeoff)})`),
    trace('compromise', picks?.compromise, 'square-open', '#047857', () => `compromise, ${weights}`),
    trace('pseudo-weights pick', picks?.pseudo, 'triangle-up-open', '#1d4ed8', () => `pseudo-weights pick, ${weights}`),
  ];
}

/** Hypervolume after each closed generation against the number of evaluations so far. */
export function hypervolumeFigure(generations, population) {
  const gens = [...generations].sort((a, b) => a.generation - b.generation);
  const data = [{
    type: 'scatter', mode: 'lines+markers', name: 'hypervolume',
    x: gens.map((g) => (g.generation + 1) * population),
    y: gens.map((g) => g.hypervolume),
    text: gens.map((g) => `generation ${g.generation}<br>HV ${fmtNum(g.hypervolume)}<br>front ${g.front_size}`),
    hovertemplate: '%{text}<extra></extra>',
    line: { color: '#2563eb', width: 2 }, marker: { size: 7 },
  }];
  const layout = baseLayout({
    xaxis: { title: { text: 'evaluations' }, rangemode: 'tozero', automargin: true },
    yaxis: { title: { text: 'hypervolume [m²·J]' }, automargin: true, exponentformat: 'power' },
    uirevision: 'hv',
  });
  if (gens.length === 0) {
    layout.annotations = [{ text: 'no generation closed yet', xref: 'paper', yref: 'paper', x: 0.5, y: 0.5, showarrow: false, font: { color: '#6b7280' } }];
  }
  return { data, layout };
}

/** Fig. 4b: each front design's own non-dominated points joined, over the overall front. */
export function designFrontsFigure(fronts, front, k, logAxes) {
  const data = [{
    type: 'scatter', mode: 'lines', name: 'overall front',
    x: front.map((e) => e.mse_total_m2), y: front.map((e) => e.energy_j),
    line: { color: '#9ca3af', width: 1.5, dash: 'dash', shape: 'hv' }, hoverinfo: 'skip',
  }];
  for (const f of fronts) {
    const color = clusterColor(f.cluster, k);
    data.push({
      type: 'scatter', mode: 'lines+markers', name: `design ${f.design_id} (cluster ${f.cluster})`,
      x: f.points.map((e) => e.mse_total_m2), y: f.points.map((e) => e.energy_j),
      customdata: f.points.map((e) => e.evaluation_id),
      hovertemplate: `design ${f.design_id} · cluster ${f.cluster}<br>MSE %{x:.4g} m² · E %{y:.4g} J<extra></extra>`,
      line: { color, width: 2 }, marker: { color, size: 8 },
    });
  }
  const type = logAxes ? 'log' : 'linear';
  const empty = fronts.length === 0
    ? [{ text: 'no front yet', xref: 'paper', yref: 'paper', x: 0.5, y: 0.5, showarrow: false, font: { color: '#6b7280' } }]
    : [];
  return {
    data,
    layout: baseLayout({
      annotations: empty,
      showlegend: true,
      // Below the plot, so it never hides points.
      legend: { font: { size: 11 }, orientation: 'h', x: 0, y: -0.22, yanchor: 'top' },
      margin: { l: 64, r: 20, t: 10, b: 40 },
      xaxis: { title: { text: 'MSE_total [m²]' }, type, automargin: true },
      yaxis: { title: { text: 'E [J]' }, type, automargin: true },
      uirevision: `design-fronts-${type}`,
    }),
  };
}

/**
 * Parallel coordinates over the 8 geometric parameters, 8 log10 weights and 2 objectives of the
 * feasible `evals`. `ranges` (the page filter's, web/src/filter.js) become the axes' brushes
 * (constraintrange), so a redraw keeps them. With `hoverId` every other line is grey and the
 * hovered one drawn last, in red. Returns {data, layout, keys, rows}: `keys[i]` is the filter key
 * of axis i, `rows[j]` the evaluation of line j.
 */
export function parcoordsFigure({ evals, paramsByCluster, params, weightNames, k, ranges = {}, hoverId = null }) {
  const rows = evals.filter(hasObjectives);
  const hovered = rows.findIndex((e) => e.evaluation_id === hoverId);
  if (hovered >= 0) rows.push(...rows.splice(hovered, 1));
  const dims = [];
  const keys = [];
  const brush = (key, toAxis = (x) => x) => {
    const intervals = ranges[key];
    if (!intervals?.length) return {};
    const axis = intervals.map(([lo, hi]) => [toAxis(lo), toAxis(hi)]);
    return { constraintrange: axis.length === 1 ? axis[0] : axis };
  };
  for (const p of params) {
    keys.push(p.name);
    dims.push({
      label: p.label,
      range: [0, p.max],
      values: rows.map((e) => paramsByCluster.get(e.cluster)?.[p.name] ?? NaN),
      ...brush(p.name),
    });
  }
  for (const n of weightNames) {
    keys.push(n);
    dims.push({ label: `log₁₀ ${n}`, values: rows.map((e) => Math.log10(e.weights[n])), ...brush(n, Math.log10) });
  }
  keys.push('mse_total_m2', 'energy_j');
  dims.push({ label: 'MSE [m²]', values: rows.map((e) => e.mse_total_m2), ...brush('mse_total_m2') });
  dims.push({ label: 'E [J]', values: rows.map((e) => e.energy_j), ...brush('energy_j') });
  const line = hovered >= 0
    ? { color: rows.map((e) => (e.evaluation_id === hoverId ? 1 : 0)), cmin: 0, cmax: 1, colorscale: [[0, '#d1d5db'], [1, '#dc2626']] }
    : { color: rows.map((e) => e.cluster), cmin: 0, cmax: Math.max(1, k - 1), colorscale: clusterColorscale() };
  return {
    data: [{
      type: 'parcoords',
      line,
      dimensions: dims,
      labelangle: -20,
      labelfont: { size: 11 },
      tickfont: { size: 10 },
    }],
    layout: baseLayout({ margin: { l: 48, r: 48, t: 64, b: 24 } }),
    keys,
    rows,
  };
}

/** Fig. 3: the fronts of several studies in one plane. */
export function overlayFigure(series, logAxes) {
  const palette = ['#111827', '#2563eb', '#dc2626', '#16a34a', '#9333ea', '#ea580c', '#0891b2'];
  const data = series.map((s, i) => ({
    type: 'scatter', mode: 'lines+markers', name: s.label,
    x: s.front.map((e) => e.mse_total_m2), y: s.front.map((e) => e.energy_j),
    hovertemplate: `${esc(s.label)}<br>MSE %{x:.4g} m² · E %{y:.4g} J<extra></extra>`,
    line: { color: palette[i % palette.length], width: 2, shape: 'hv' },
    marker: { color: palette[i % palette.length], size: 7 },
  }));
  const type = logAxes ? 'log' : 'linear';
  return {
    data,
    layout: baseLayout({
      showlegend: true,
      // Below the plot, so it never hides points.
      legend: { font: { size: 11 }, orientation: 'h', x: 0, y: -0.22, yanchor: 'top' },
      margin: { l: 64, r: 20, t: 10, b: 40 },
      xaxis: { title: { text: 'MSE_total [m²]' }, type, automargin: true },
      yaxis: { title: { text: 'E [J]' }, type, automargin: true },
      uirevision: `overlay-${type}`,
    }),
  };
}

/** CoM against the reference, one row per axis, for the selected (and pinned) flight. */
export function comFigure(runs) {
  const axes = ['x', 'y', 'z'];
  const colors = ['#dc2626', '#16a34a', '#2563eb'];
  const data = [];
  runs.forEach((run, r) => {
    const t = run.samples.map((s) => s.time_s);
    axes.forEach((a, i) => {
      const yaxis = i === 0 ? 'y' : `y${i + 1}`;
      data.push({
        type: 'scatter', mode: 'lines', name: `${run.label} CoM ${a}`, x: t, y: run.samples.map((s) => s.com_m[i]),
        yaxis, line: { color: colors[i], width: r === 0 ? 2 : 1.5, dash: r === 0 ? 'solid' : 'dot' },
      });
      if (r === 0) {
        data.push({
          type: 'scatter', mode: 'lines', name: `reference ${a}`, x: t, y: run.samples.map((s) => s.com_ref_m[i]),
          yaxis, line: { color: '#6b7280', width: 1.5, dash: 'dash' },
        });
      }
    });
  });
  const layout = baseLayout({
    margin: { l: 64, r: 12, t: 26, b: 40 },
    showlegend: false,
    hovermode: 'x unified',
    title: { text: 'CoM (solid) vs reference (dashed)' + (runs.length > 1 ? ', pinned dotted' : ''), font: { size: 12 }, x: 0.02, y: 0.99 },
    xaxis: { title: { text: 'time [s]' }, anchor: 'y3', automargin: true },
    yaxis: { title: { text: 'x [m]' }, domain: [0.7, 1], automargin: true },
    yaxis2: { title: { text: 'y [m]' }, domain: [0.36, 0.64], automargin: true },
    yaxis3: { title: { text: 'z [m]' }, domain: [0, 0.3], automargin: true },
    shapes: [],
  });
  return { data, layout };
}

/** One line per jet of `key` (thrusts_n or throttles_pct) over time. */
export function jetsFigure(run, key, title, unit) {
  const jetPalette = ['#2563eb', '#dc2626', '#16a34a', '#9333ea', '#ea580c', '#0891b2'];
  const t = run.samples.map((s) => s.time_s);
  const n = run.samples[0]?.[key]?.length ?? 0;
  const data = Array.from({ length: n }, (_, j) => ({
    // "l_arm_jet_turbine" → "l_arm": the legend must fit one row above a narrow plot.
    type: 'scatter', mode: 'lines', name: (run.jets?.[j] ?? `jet ${j}`).replace(/_?jet_turbine$|_?turbine$/, ''),
    x: t, y: run.samples.map((s) => s[key][j]), line: { color: jetPalette[j % jetPalette.length], width: 1.5 },
  }));
  return {
    data,
    layout: baseLayout({
      margin: { l: 64, r: 12, t: 24, b: 36 },
      showlegend: true,
      legend: { orientation: 'h', font: { size: 10 }, x: 1, xanchor: 'right', y: 1.18 },
      hovermode: 'x unified',
      title: { text: title, font: { size: 12 }, x: 0.02, y: 0.98 },
      xaxis: { title: { text: 'time [s]' }, automargin: true },
      yaxis: { title: { text: unit }, automargin: true },
      shapes: [],
    }),
  };
}

/** A vertical line at time `t` on the time-series plots (the replay clock). */
export function timeCursor(t) {
  return [{ type: 'line', xref: 'x', yref: 'paper', x0: t, x1: t, y0: 0, y1: 1, line: { color: '#f59e0b', width: 1.5 } }];
}

/**
 * The study's sensitivity reading (paper §III-B): per parameter, the size-weighted mean
 * within-cluster std and the whole design set's std, both over the parameter's range over the
 * set; horizontal bars, the parameter that varies most within clusters on top.
 */
export function sensitivityFigure(rows, params) {
  const label = (name) => params.find((p) => p.name === name)?.label ?? name;
  // Plotly draws the first category at the bottom: reverse so rank 1 is on top.
  const ordered = [...rows].sort((a, b) => b.rank - a.rank);
  const y = ordered.map((r) => label(r.parameter));
  const bar = (key, name, color) => ({
    type: 'bar', orientation: 'h', name, y,
    x: ordered.map((r) => r[key] ?? 0),
    text: ordered.map((r) => `${label(r.parameter)} (rank ${r.rank})<br>${name}: ${fmtNum(r[key], 3)} of the range ${fmtNum(r.range)}`),
    textposition: 'none',
    hovertemplate: '%{text}<extra></extra>',
    marker: { color },
  });
  return {
    data: [
      bar('total_std_over_range', 'over all designs', '#cbd5e1'),
      bar('within_cluster_std_over_range', 'within clusters', '#2563eb'),
    ],
    layout: baseLayout({
      barmode: 'group',
      showlegend: true,
      xaxis: { title: { text: 'std / range over the designs' }, rangemode: 'tozero', automargin: true },
      yaxis: { automargin: true },
      legend: { orientation: 'h', y: 1.12 },
      margin: { l: 8, r: 16, t: 32, b: 40 },
      uirevision: 'sensitivity',
    }),
  };
}

/**
 * The survey view: every feasible flight of a design survey at its (MSE_total, E), coloured by
 * cluster, the clusters' representatives as black-ringed diamonds on top. `flights` are
 * {design_id, cluster, representative, objectives: [mse, e] | null}.
 */
export function surveyFigure({ flights, k, logAxes }) {
  const feasible = flights.filter((f) => Array.isArray(f.objectives));
  const cmax = Math.max(1, k - 1);
  const trace = (list, name, extra) => ({
    type: 'scattergl',
    mode: 'markers',
    name,
    x: list.map((f) => f.objectives[0]),
    y: list.map((f) => f.objectives[1]),
    text: list.map((f) => `design ${f.design_id} · cluster ${f.cluster}${f.representative ? ' (representative)' : ''}`
      + `<br>MSE ${fmtNum(f.objectives[0])} m² · E ${fmtNum(f.objectives[1])} J`),
    hoverinfo: 'text',
    marker: {
      color: list.map((f) => f.cluster), cmin: 0, cmax, colorscale: clusterColorscale(), ...extra,
    },
  });
  const members = feasible.filter((f) => !f.representative);
  const reps = feasible.filter((f) => f.representative);
  const axis = (title) => ({ title: { text: title }, type: logAxes ? 'log' : 'linear', zeroline: false });
  return {
    data: [
      trace(members, 'members', { size: 5, opacity: 0.7 }),
      trace(reps, 'representatives', { size: 11, symbol: 'diamond', line: { color: FRONT_COLOR, width: 2 } }),
    ],
    layout: baseLayout({ xaxis: axis('MSE_total [m²]'), yaxis: axis('E [J]') }),
  };
}
