// Survey page: every design's (MSE_total, E) coloured by cluster with the representatives
// marked, the within-cluster variance fractions, the main effects (SRC) and the per-cluster
// spread against the representative. Live while the survey runs: new flights arrive over the
// study's WebSocket and the statistics are refetched (at most every few seconds).
import { api, esc, fmtNum, pageData, studyEvents } from './api.js';
import { PLOT_CONFIG, surveyFigure } from './charts.js';

const page = pageData();
const id = page.study_id;
const $ = (x) => document.getElementById(x);
const REFETCH_MS = 3000;

const state = {
  report: null,
  /** design_id → flight ({design_id, cluster, representative, objectives}) */
  flights: new Map(),
  repIds: new Set(),
  done: 0,
  total: 0,
  status: null,
  drawPending: false,
  lastFetch: 0,
  fetchTimer: null,
};

function header() {
  const r = state.report;
  if (!r) return;
  const status = state.status ?? r.state;
  $('state-badge').textContent = status;
  $('state-badge').className = `badge ${status}`;
  const total = state.total || r.design_count;
  const done = Math.max(state.done, r.statistics.flown);
  $('progress-bar').style.width = `${total ? Math.min(100, (100 * done) / total) : 0}%`;
  const s = r.statistics;
  $('progress-text').textContent = `${done}/${total} designs flown · ${s.feasible} feasible · ${s.failed} failed`;
  $('survey-settings').textContent = `${r.design_count} designs (seed ${r.seed}) in K ${r.k} clusters · track ${r.track}`
    + ` · weights ${r.weights.join(', ')} · flight time ${fmtNum(s.flight_wall_s)} s`;
}

function drawPlot() {
  state.drawPending = false;
  if (!state.report) return;
  const fig = surveyFigure({ flights: [...state.flights.values()], k: state.report.k, logAxes: $('log-axes').checked });
  window.Plotly.react('survey-plot', fig.data, fig.layout, PLOT_CONFIG);
}

function scheduleDraw() {
  if (state.drawPending) return;
  state.drawPending = true;
  requestAnimationFrame(drawPlot);
}

const frac = (v) => (v === null || v === undefined ? '–' : v.toFixed(4));

function tables() {
  const s = state.report.statistics;
  $('variance-table').querySelector('tbody').innerHTML = s.variance
    .map((v) => `<tr><th>${esc(v.response)}</th><td>${frac(v.within_cluster_fraction)}</td></tr>`).join('');
  $('effects-method').textContent = `${s.main_effects_method}; bars: |SRC| (blue +, red −).`;
  const params = s.main_effects[0]?.parameters.map((p) => p.parameter) ?? [];
  $('effects-table').querySelector('thead').innerHTML = `<tr><th>Parameter</th>${s.main_effects
    .map((m) => `<th>${esc(m.response)}<br><span class="muted small">n ${m.n} · R² ${frac(m.r_squared)}</span></th>`)
    .join('')}</tr>`;
  $('effects-table').querySelector('tbody').innerHTML = params.map((name, j) => `<tr data-parameter="${esc(name)}"><th>${esc(name)}</th>${s.main_effects
    .map((m) => {
      const v = m.parameters[j].src;
      if (v === null || v === undefined) return '<td>–</td>';
      const width = Math.min(100, Math.abs(v) * 100).toFixed(1);
      const colour = v >= 0 ? '#2563eb' : '#dc2626';
      return `<td><span style="display:inline-block;width:4em">${v >= 0 ? '+' : ''}${v.toFixed(3)}</span>`
        + `<span style="display:inline-block;height:0.7em;width:${width}px;background:${colour}"></span></td>`;
    }).join('')}</tr>`).join('');
  const spread = (o) => (o.members ? `${fmtNum(o.members.mean)} ± ${fmtNum(o.members.std)}` : '–');
  const range = (o) => (o.members ? `${fmtNum(o.members.min)} – ${fmtNum(o.members.max)}` : '–');
  $('clusters-table').querySelector('tbody').innerHTML = s.clusters.map((c) => `<tr><td>${c.cluster}</td>`
    + `<td>${c.representative_id}</td><td>${c.size}</td><td>${c.flown}</td><td>${c.feasible}</td>${c.objectives
      .map((o) => `<td>${fmtNum(o.representative)}</td><td>${spread(o)}</td><td>${range(o)}</td>`
        + `<td>${fmtNum(o.mean_abs_deviation_from_representative)}</td>`).join('')}</tr>`).join('');
}

async function fetchReport() {
  state.lastFetch = Date.now();
  state.fetchTimer = null;
  try {
    const r = await api('GET', `/api/surveys/${id}`);
    state.report = r;
    state.repIds = new Set(r.statistics.clusters.map((c) => c.representative_id));
    for (const f of r.flights) state.flights.set(f.design_id, f);
    header();
    tables();
    scheduleDraw();
  } catch (e) {
    $('live-status').textContent = `Could not load the survey: ${e.message}`;
  }
}

/** Refetches the statistics, at most once per REFETCH_MS. */
function scheduleFetch() {
  if (state.fetchTimer) return;
  const wait = Math.max(0, REFETCH_MS - (Date.now() - state.lastFetch));
  state.fetchTimer = setTimeout(fetchReport, wait);
}

function onEvent(ev) {
  if (ev.type === 'state') {
    state.status = ev.state;
    state.done = ev.evaluations_done;
    state.total = ev.evaluations_total;
    header();
    scheduleFetch();
  } else if (ev.type === 'evaluation') {
    const e = ev.evaluation;
    state.done = ev.evaluations_done;
    state.total = ev.evaluations_total;
    state.flights.set(e.design_id, {
      design_id: e.design_id,
      cluster: e.cluster,
      representative: state.repIds.has(e.design_id),
      objectives: e.feasible && Number.isFinite(e.mse_total_m2) ? [e.mse_total_m2, e.energy_j] : null,
    });
    header();
    scheduleDraw();
    scheduleFetch();
  }
}

$('log-axes').addEventListener('change', scheduleDraw);
const events = studyEvents(id, {
  onEvent,
  onStatus: (s) => { $('live-status').textContent = s === 'open' ? 'live' : s; },
  onOpen: scheduleFetch,
});
await events.ready;
await fetchReport();
