// Study page: live Pareto view, generation playback, hypervolume, Fig. 4b design fronts,
// parallel coordinates, the overlay of several studies' fronts, and the selected point's detail.
//
// Data flow: open the WebSocket first, then fetch the study and its evaluations, and merge
// both by evaluation_id, so no evaluation finished between the two is lost or doubled.
//
// Linked views: one filter (web/src/filter.js) and one hovered point for every plot and table.
// The filter lives in the URL's query string and every draw applies it from `state.filter`, so
// a live study's redraws keep it (the parallel coordinates' brushes are drawn from it too).
import { api, esc, fmtDuration, fmtNum, pageData, studyEvents } from './api.js';
import {
  PARETO_CONFIG, PLOT_CONFIG, designFrontsFigure, hypervolumeFigure, overlayFigure, paretoFigure, parcoordsFigure,
  sensitivityFigure,
} from './charts.js';
import { createDetail } from './detail.js';
import {
  OBJECTIVES, applyFilter, fromQuery, isActive, passesSets, sameFilter, toQuery, withRange,
} from './filter.js';
import { createFilterBar } from './filterbar.js';
import { createHoverCard } from './hovercard.js';
import { designFronts, nonDominated, upToGeneration } from './pareto.js';
import { createPicks, rowsById, weightsParam } from './picks.js';
import { statisticName } from './robust.js';

const page = pageData();
const studyId = page.study_id;
const $ = (id) => document.getElementById(id);
/** The filter's range keys besides the objectives: the design parameters and the weights. */
const RANGE_KEYS = [...page.params.map((p) => p.name), ...page.weights];
const initialFilter = fromQuery(location.search, RANGE_KEYS);

const state = {
  study: null,
  /** evaluation_id → EvaluationView */
  evals: new Map(),
  /** generation → {generation, hypervolume, front_size} */
  generations: new Map(),
  /** Generation shown by the slider; null = follow the newest. */
  shownGeneration: null,
  selectedId: null,
  pinnedId: null,
  /** The selected point's stress-test cloud on the Pareto view (traces), or null. */
  stressCloud: null,
  paramsByCluster: new Map(),
  overlay: new Map(),
  /** The one filter of every view (web/src/filter.js), as in the URL. */
  filter: initialFilter.filter,
  /** What the URL's filter held that could not be read. */
  filterErrors: initialFilter.errors,
  /** The evaluation hovered in any view, or null. */
  hoverId: null,
  /** Redraws so far (the browser test checks a redraw keeps the filter). */
  draws: 0,
};

const filterBar = createFilterBar({
  labels: {
    ...Object.fromEntries(page.params.map((p) => [p.name, p.label])),
    ...Object.fromEntries(page.weights.map((n) => [n, n])),
    mse_total_m2: 'MSE_total [m²]',
    energy_j: 'E [J]',
  },
  onChange: (f) => setFilter(f),
});
const hoverCard = createHoverCard({ page, paramsByCluster: state.paramsByCluster });

/** Makes `f` the page's filter: the URL follows (replaceState, no new history entry), all views redraw. */
function setFilter(f) {
  if (sameFilter(f, state.filter)) return;
  state.filter = f;
  const query = toQuery(f, new URLSearchParams(location.search), RANGE_KEYS).toString();
  history.replaceState(null, '', `${location.pathname}${query ? `?${query}` : ''}${location.hash}`);
  draw();
}

// The server's knees, compromise and pseudo-weights picks on the front; redrawn when they arrive.
const picks = createPicks(studyId, () => scheduleDraw());

const detail = createDetail({
  studyId,
  page,
  onPinChange: (id) => { state.pinnedId = id; scheduleDraw(); },
  onStress: (traces) => { state.stressCloud = traces; scheduleDraw(); },
});

// ---- header ----------------------------------------------------------------------------------

function updateHeader() {
  const s = state.study;
  if (!s) return;
  const badge = $('state-badge');
  badge.textContent = s.state;
  badge.className = `badge ${s.state}`;
  const total = s.evaluations_total || 0;
  const done = s.evaluations_done || 0;
  $('progress-bar').style.width = `${total ? Math.min(100, (100 * done) / total) : 0}%`;
  const closed = s.generation_done !== null && s.generation_done !== undefined;
  // GET /api/studies/{id} lists the closed generations under "generations"; the planned count
  // is "generations_planned" there (and "generations" in the list and state events).
  const generationsTotal = s.generations_planned ?? (Array.isArray(s.generations) ? null : s.generations);
  const eta = s.state === 'running' && Number.isFinite(s.eta_s) ? ` · ETA ${fmtDuration(s.eta_s)}` : '';
  $('progress-text').textContent = `${closed ? `generation ${s.generation_done} of ${generationsTotal ?? '–'}` : 'no generation closed'}`
    + ` · ${done}/${total} evaluations${eta}`;
  $('stop-study').disabled = !(s.state === 'running' || s.state === 'queued');
  $('resume-study').disabled = !(s.state === 'stopped' || s.state === 'failed');
  updateSlurmStatus(s.executor);
  updateStopRule(s);
  updateRobustHelp(s.config?.robust);
  const err = $('study-error');
  err.hidden = !s.error;
  err.textContent = s.error ? `Error: ${s.error}` : '';
}

/** The stop rule, why the study finished early, and its note: all as text, never markup. */
function updateStopRule(s) {
  const rule = s.stop_when_stalled;
  $('stop-rule').hidden = !rule;
  $('stop-rule').textContent = rule
    ? `Stop rule ${rule.generations}:${rule.tolerance}: finishes after generation g ≥ ${rule.generations} once 0 < HV_g < (1 + ${rule.tolerance}) × HV_(g−${rule.generations}).`
    : '';
  $('finish-reason').hidden = !s.finish_reason;
  $('finish-reason').textContent = s.finish_reason ? `Finished early: ${s.finish_reason}` : '';
  showNote(s.note ?? '');
}

/** What a robust study's points and whiskers are (the stored settings, docs/api.md). */
function updateRobustHelp(robust) {
  const line = $('robust-help');
  line.hidden = !robust;
  if (!robust) return;
  line.textContent = `Robust study: each point is the ${statisticName(robust.statistic)} of each objective over the`
    + ` ${robust.scenario_count} scenarios of set ${robust.scenarios} (scenario seed ${robust.scenario_seed}) that flew;`
    + ` its whiskers span, per objective, the min–max over those scenarios (grey; red for the selected point).`
    + ` An evaluation with more than ${robust.max_failure} of its scenarios failed is infeasible.`;
}

/** Whether the note box holds edits not saved yet (a refresh must not overwrite them). */
let noteDirty = false;
function showNote(note) {
  $('note-view').textContent = note;
  $('note-view').hidden = note === '';
  if (!noteDirty) $('note-text').value = note;
  if (note !== '') $('note-section').open = true;
}
$('note-text').addEventListener('input', () => { noteDirty = true; $('note-status').textContent = 'not saved'; });
$('save-note').addEventListener('click', async () => {
  const button = $('save-note');
  button.disabled = true;
  try {
    const saved = await api('PUT', `/api/studies/${studyId}/note`, { note: $('note-text').value });
    noteDirty = false;
    if (state.study) state.study.note = saved.note;
    showNote(saved.note);
    $('note-status').textContent = 'saved';
  } catch (e) {
    $('note-status').textContent = `Could not save the note: ${e.message}`;
  } finally {
    button.disabled = false;
  }
});

/** A Slurm study's job ids and how many of its array tasks are in each state. */
function updateSlurmStatus(ex) {
  const line = $('slurm-status');
  if (!line || !ex) return;
  line.hidden = ex.kind !== 'slurm';
  if (line.hidden) return;
  const states = Object.entries(ex.slurm_task_states ?? {}).map(([k, n]) => `${n} ${k}`).join(', ');
  line.textContent = ex.slurm_jobs?.length
    ? `Slurm, generation ${ex.slurm_generation}: job ${ex.slurm_jobs.join(', ')} · tasks: ${states}`
    : 'Slurm: no job submitted yet';
}

async function studyAction(action) {
  try {
    const r = await api('POST', `/api/studies/${studyId}/${action}`);
    if (r?.state) state.study.state = r.state;
    updateHeader();
  } catch (e) {
    $('study-error').textContent = `Could not ${action}: ${e.message}`;
    $('study-error').hidden = false;
  }
}
$('stop-study').addEventListener('click', () => studyAction('stop'));
$('resume-study').addEventListener('click', () => studyAction('resume'));

// ---- data ------------------------------------------------------------------------------------

function addEvaluation(e) {
  state.evals.set(e.evaluation_id, e);
}

function addGeneration(g) {
  state.generations.set(g.generation, g);
}

function onEvent(ev) {
  if (ev.type === 'evaluation') {
    addEvaluation(ev.evaluation);
    if (state.study) {
      state.study.evaluations_done = ev.evaluations_done;
      state.study.evaluations_total = ev.evaluations_total;
    }
  } else if (ev.type === 'generation') {
    addGeneration(ev);
    if (state.study) {
      state.study.generation_done = Math.max(state.study.generation_done ?? -1, ev.generation);
      state.study.hypervolume = ev.hypervolume;
    }
  } else if (ev.type === 'state') {
    if (!state.study) return;
    for (const key of ['state', 'stop_requested', 'evaluations_done', 'evaluations_total', 'error', 'queue_position']) {
      if (key in ev) state.study[key] = ev[key];
    }
    // A state message also stands for events a slow client missed: fetch what is not here.
    if (ev.evaluations_done > state.evals.size) catchUp();
    refreshHeaderSoon();
  } else {
    return;
  }
  updateHeader();
  scheduleDraw();
}

let catchingUp = null;
/** Fetches the evaluations after the newest one here (and the closed generations). */
function catchUp() {
  if (catchingUp) return catchingUp;
  catchingUp = (async () => {
    try {
      const newest = Math.max(0, ...state.evals.keys());
      const evals = await api('GET', `/api/studies/${studyId}/evaluations?after=${newest}`);
      for (const e of evals) addEvaluation(e);
      await refreshHeader();
      scheduleDraw();
    } catch (e) {
      $('live-status').textContent = `could not catch up: ${e.message}`;
    } finally {
      catchingUp = null;
    }
  })();
  return catchingUp;
}

/** Rereads the study (progress, ETA, closed generations) without touching the evaluations. */
async function refreshHeader() {
  const study = await api('GET', `/api/studies/${studyId}`);
  state.study = study;
  for (const g of study.generations ?? []) addGeneration(g);
  updateHeader();
}

let headerTimer = null;
function refreshHeaderSoon() {
  if (headerTimer) return;
  headerTimer = setTimeout(() => { headerTimer = null; refreshHeader().catch(() => {}); }, 300);
}
// The ETA is computed by the server from the run's pace: reread it while the study runs.
setInterval(() => {
  if (state.study?.state === 'running') refreshHeader().catch(() => {});
}, 5000);

async function loadAll() {
  const study = await api('GET', `/api/studies/${studyId}`);
  state.study = study;
  for (const g of study.generations ?? []) addGeneration(g);
  for (const r of study.representatives ?? []) state.paramsByCluster.set(r.cluster, r.params);
  updateHeader();
  drawSensitivity(study.sensitivity);
  const evals = await api('GET', `/api/studies/${studyId}/evaluations`);
  for (const e of evals) addEvaluation(e);
  scheduleDraw();
}

// ---- drawing ---------------------------------------------------------------------------------

let drawPending = false;
/** Redraws at most every 400 ms while evaluations stream in. */
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  setTimeout(() => { drawPending = false; draw(); }, 400);
}

function newestGeneration(all) {
  let g = 0;
  for (const e of all) g = Math.max(g, e.generation);
  return g;
}

function draw() {
  if (!state.study) return;
  state.draws += 1;
  const all = [...state.evals.values()].sort((a, b) => a.evaluation_id - b.evaluation_id);
  const newest = newestGeneration(all);
  const slider = $('gen-slider');
  slider.max = String(newest);
  const g = state.shownGeneration === null ? newest : Math.min(state.shownGeneration, newest);
  slider.value = String(g);
  const shown = upToGeneration(all, g);
  const studyFront = nonDominated(shown);
  // Under a filter every view draws the filtered rows, and the front is theirs.
  const filtered = applyFilter(state.filter, shown, state.paramsByCluster);
  const front = nonDominated(filtered);
  const filtering = isActive(state.filter);
  const frontName = filtering ? `on the front of the ${filtered.length} filtered flights` : 'on the front';
  const k = state.study.k ?? state.study.config?.clustering?.k ?? 1;
  const logAxes = $('log-axes').checked;
  const pruned = filtered.filter((e) => e.pruned).length;
  const infeasible = filtered.filter((e) => !e.feasible && !e.pruned).length;
  $('gen-label').textContent = `up to generation ${g} of ${newest}${state.shownGeneration === null ? ' (live)' : ''}`
    + ` · ${filtering ? `${filtered.length} of ${shown.length} flights pass the filter` : `${shown.length} flights`}`
    + `, ${infeasible} infeasible, ${pruned} pruned, ${front.length} on the ${filtering ? 'filtered front' : 'front'}`;
  filterBar.render(state.filter, {
    k, newest, kept: filtered.length, total: shown.length, errors: state.filterErrors,
  });

  // The picks are of the study's front over all evaluations: marked only when that is the one
  // shown, and under a filter only where they pass it.
  const live = g === newest;
  const frontIds = studyFront.map((e) => e.evaluation_id);
  if (live) picks.update(frontIds, pickWeights());
  const chosen = live ? picks.current(frontIds) : null;
  updatePickStatus(chosen, live, filtering);
  const visibleIds = filtering ? new Set(filtered.map((e) => e.evaluation_id)) : null;

  const pareto = paretoFigure({
    evals: filtered, front, k, weightNames: page.weights, logAxes,
    selectedId: state.selectedId, pinnedId: state.pinnedId, hoverId: paretoHoverId(), picks: chosen,
    frontName, visibleIds,
  });
  if (state.stressCloud) pareto.data.push(...state.stressCloud);
  Plotly.react('pareto-plot', pareto.data, pareto.layout, PARETO_CONFIG);
  wire('pareto-plot', wirePareto);

  const population = state.study.population ?? state.study.config?.nsga2?.population_size ?? 1;
  const hv = hypervolumeFigure([...state.generations.values()], population);
  Plotly.react('hv-plot', hv.data, hv.layout, PLOT_CONFIG);

  const fronts = designFrontsFigure(designFronts(filtered, front), front, k, logAxes);
  if (filtering) fronts.data[0].name = `front of the ${filtered.length} filtered flights`;
  Plotly.react('design-fronts-plot', fronts.data, fronts.layout, PLOT_CONFIG);
  wire('design-fronts-plot', wireHoverSource);

  // The parallel coordinates draw every feasible row the other parts of the filter keep; the
  // ranges are their brushes, so the lines outside them are the greyed context.
  parcoordsRows = shown.filter((e) => passesSets(state.filter, e));
  drawParcoords(k);
  $('front-title').textContent = filtering ? `Front of the ${filtered.length} filtered flights` : 'Current front';
  drawFrontTable(front, chosen);
  drawOverlay(front, filtering);
}

/** Attaches a plot's event handlers once, after its first draw (Plotly adds `.on` then). */
const wired = new Set();
function wire(id, how) {
  if (wired.has(id)) return;
  wired.add(id);
  how($(id));
}

/** The weight slider's (MSE_total, E) weights as the API's `weights` parameter. */
function pickWeights() {
  return weightsParam(Number($('pick-weight').value));
}

/** One line on what the marks show: the picks, or why there are none. */
function updatePickStatus(chosen, live, filtering) {
  const line = $('pick-status');
  const ids = (report) => report.picked.map((e) => e.evaluation_id).join(', ');
  if (!live) {
    line.textContent = 'Picks are of the front of all evaluations: move the generation slider to the newest to see them.';
  } else if (picks.error()) {
    line.textContent = `Could not pick: ${picks.error()}`;
  } else if (!chosen) {
    line.textContent = 'picking…';
  } else if (chosen.knee.front.length === 0) {
    line.textContent = chosen.knee.message;
  } else {
    line.textContent = `${chosen.knee.picked.length ? `knee: eval ${ids(chosen.knee)}` : chosen.knee.message}`
      + ` · compromise: eval ${ids(chosen.compromise)} · pseudo-weights: eval ${ids(chosen.pseudo)}`
      + (filtering ? ' (picked on the front of all flights; marked where they pass the filter)' : '');
  }
}

/** The study-level sensitivity reading; fixed once the study exists, drawn once. */
function drawSensitivity(rows) {
  const has = Array.isArray(rows) && rows.length > 0;
  $('sensitivity-empty').hidden = has;
  $('sensitivity-plot').hidden = !has;
  if (!has) return;
  const fig = sensitivityFigure(rows, page.params);
  Plotly.react('sensitivity-plot', fig.data, fig.layout, PLOT_CONFIG);
}

/** Rows and axis keys of the parallel coordinates as last drawn (line j is parcoordsDrawn.rows[j]). */
let parcoordsRows = [];
let parcoordsDrawn = { rows: [], keys: [] };
/** True while a mouse button is down on the parallel coordinates: a redraw would end a brush drag. */
let brushing = false;
function drawParcoords(k) {
  if (brushing) return;
  const fig = parcoordsFigure({
    evals: parcoordsRows, paramsByCluster: state.paramsByCluster, params: page.params, weightNames: page.weights, k,
    ranges: state.filter.ranges, hoverId: state.hoverId,
  });
  const el = $('parcoords-plot');
  const empty = fig.rows.length === 0;
  $('parcoords-empty').hidden = !empty;
  el.hidden = empty;
  if (empty) return;
  parcoordsDrawn = { rows: fig.rows, keys: fig.keys };
  Plotly.react(el, fig.data, fig.layout, PLOT_CONFIG);
  wire('parcoords-plot', wireParcoords);
}

/** A brush moved (or Plotly.restyle set a constraintrange): the axes it names become the filter's ranges. */
function onParcoordsRestyle(ev) {
  const changed = Object.keys(ev?.[0] ?? {})
    .map((attr) => /^dimensions\[(\d+)\]\.constraintrange$/.exec(attr)).filter(Boolean).map((m) => Number(m[1]));
  if (changed.length === 0) return;
  let f = state.filter;
  for (const i of changed) {
    const key = parcoordsDrawn.keys[i];
    const dim = $('parcoords-plot').data?.[0]?.dimensions?.[i];
    if (!key || !dim) continue;
    const cr = dim.constraintrange;
    const axis = !cr ? [] : Array.isArray(cr[0]) ? cr : [cr];
    // Weights are drawn as log10: the filter holds the multipliers.
    const intervals = page.weights.includes(key) ? axis.map(([lo, hi]) => [10 ** lo, 10 ** hi]) : axis;
    if (!sameIntervals(intervals, f.ranges[key] ?? [])) f = withRange(f, key, intervals);
  }
  setFilter(f);
}

/** Equal up to a relative 1e-9 (a range read back from its log10 axis is not bit-exact). */
function sameIntervals(a, b) {
  const close = (x, y) => Math.abs(x - y) <= 1e-9 * Math.max(Math.abs(x), Math.abs(y));
  return a.length === b.length && a.every(([lo, hi], i) => close(lo, b[i][0]) && close(hi, b[i][1]));
}

function wireParcoords(el) {
  el.on('plotly_restyle', onParcoordsRestyle);
  // Parcoords hover names the line under the mouse (curveNumber = line index).
  el.on('plotly_hover', (ev) => setHover(parcoordsDrawn.rows[ev?.curveNumber]?.evaluation_id ?? null, 'parcoords'));
  el.on('plotly_unhover', () => setHover(null, 'parcoords'));
  el.addEventListener('pointerdown', () => { brushing = true; });
  window.addEventListener('pointerup', () => {
    if (!brushing) return;
    brushing = false;
    scheduleDraw();
  });
}

/** A box on the Pareto view's main plane sets both objective ranges; a double click clears them. */
function wirePareto(el) {
  el.on('plotly_selected', (ev) => {
    const x = ev?.range?.x;
    const y = ev?.range?.y;
    if (!x || !y) return;
    // Plotly gives a log axis' box in data values already (not log10). The box narrows the
    // objective ranges already set (a brush), as it can only enclose points drawn in them.
    const narrow = (f, key, box) => withRange(f, key, intersect(f.ranges[key], box));
    setFilter(narrow(narrow(state.filter, 'mse_total_m2', x), 'energy_j', y));
    clearSelection(el);
  });
  el.on('plotly_deselect', () => {
    if (clearingSelection) return;
    const ranges = { ...state.filter.ranges };
    for (const key of OBJECTIVES) delete ranges[key];
    setFilter({ ...state.filter, ranges });
  });
  wireHoverSource(el);
}

let clearingSelection = false;
/**
 * Drops Plotly's own box and selected-point dimming once the box is the filter: the plot then
 * draws only the filtered rows, and a box left standing would catch the mouse (no hover).
 */
async function clearSelection(el) {
  clearingSelection = true;
  try {
    await Plotly.relayout(el, { selections: [] });
    await Plotly.restyle(el, { selectedpoints: [null] });
  } finally {
    clearingSelection = false;
  }
}

/** The parts of `intervals` inside `[lo, hi]` (all of the box when there are none, or none overlap). */
function intersect(intervals, [lo, hi]) {
  const parts = (intervals ?? []).map(([a, b]) => [Math.max(a, lo), Math.min(b, hi)]).filter(([a, b]) => a <= b);
  return parts.length ? parts : [[lo, hi]];
}

/** A plot whose points carry their evaluation id as customdata reports what is hovered. */
function wireHoverSource(el) {
  el.on('plotly_click', onPlotClick);
  el.on('plotly_hover', (ev) => {
    const id = ev.points?.[0]?.customdata;
    if (Number.isFinite(id)) setHover(id, el.id);
  });
  el.on('plotly_unhover', () => setHover(null, el.id));
}

let hoverSource = null;
/**
 * One hovered point for every view: its front-table row, its parallel-coordinates line (the
 * others grey), a ring in the Pareto view (unless it is hovered there: Plotly shows it) and its
 * whole record in the hover card.
 */
function setHover(id, source) {
  const next = id === undefined ? null : id;
  if (next === state.hoverId) return;
  state.hoverId = next;
  hoverSource = source;
  for (const row of $('front-table').querySelectorAll('tr[data-eval]')) {
    row.classList.toggle('hovered', Number(row.dataset.eval) === next);
  }
  hoverCard.show(next === null ? null : state.evals.get(next) ?? null);
  drawParcoords(state.study?.k ?? 1);
  if (source !== 'pareto-plot') scheduleDraw();
}

/** The ring of the Pareto view: only for a point hovered in another view. */
function paretoHoverId() {
  return hoverSource === 'pareto-plot' ? null : state.hoverId;
}

function drawFrontTable(front, chosen) {
  // Pseudo-weights and knee flags come with the picks (the same for every method).
  const decided = rowsById(chosen?.knee);
  const rows = front.map((e) => {
    const d = decided.get(e.evaluation_id);
    const cls = [e.evaluation_id === state.selectedId ? 'selected' : '', e.evaluation_id === state.hoverId ? 'hovered' : ''];
    return `<tr data-eval="${e.evaluation_id}" class="${cls.join(' ').trim()}">
      <td>${e.evaluation_id}</td><td>${e.generation}</td><td>${e.design_id}</td><td>${e.cluster}</td>
      <td class="num">${fmtNum(e.mse_total_m2)}</td><td class="num">${fmtNum(e.energy_j)}</td>
      <td class="num" data-col="pw-mse">${d ? d.pseudo_weights[0].toFixed(3) : '–'}</td>
      <td class="num" data-col="pw-e">${d ? d.pseudo_weights[1].toFixed(3) : '–'}</td>
      <td data-col="knee">${d ? (d.knee ? '★ knee' : '') : '–'}</td></tr>`;
  });
  $('front-table').querySelector('tbody').innerHTML = rows.join('')
    || '<tr class="empty"><td colspan="9">No feasible flight yet.</td></tr>';
}

function drawOverlay(front, filtering) {
  const s = state.study;
  const label = `#${studyId} ${s.name} (K=${s.k ?? '?'})${filtering ? ', filtered' : ''}`;
  const series = [{ label, front }];
  for (const [id, other] of [...state.overlay].sort((a, b) => a[0] - b[0])) {
    if (id !== studyId) series.push(other);
  }
  const fig = overlayFigure(series, $('log-axes').checked);
  Plotly.react('overlay-plot', fig.data, fig.layout, PLOT_CONFIG);
}

// ---- interaction -----------------------------------------------------------------------------

function select(evalId) {
  const e = state.evals.get(evalId);
  if (!e) return;
  state.selectedId = evalId;
  detail.show(e, state.study);
  scheduleDraw();
}

function onPlotClick(ev) {
  const id = ev.points?.[0]?.customdata;
  if (Number.isFinite(id)) select(id);
}

$('front-table').addEventListener('click', (ev) => {
  const row = ev.target.closest('tr[data-eval]');
  if (row) select(Number(row.dataset.eval));
});
$('front-table').addEventListener('mouseover', (ev) => {
  const row = ev.target.closest('tr[data-eval]');
  if (row) setHover(Number(row.dataset.eval), 'front-table');
});
$('front-table').addEventListener('mouseleave', () => setHover(null, 'front-table'));
$('log-axes').addEventListener('change', () => scheduleDraw());

// The weight slider: weight w on MSE_total, 1 − w on E, for the compromise and pseudo-weights picks.
function showPickWeight() {
  const slider = $('pick-weight');
  slider.dataset.weights = pickWeights();
  const [a, b] = slider.dataset.weights.split(',');
  $('pick-weight-label').textContent = `MSE_total ${a} · E ${b}`;
}
$('pick-weight').addEventListener('input', () => { showPickWeight(); scheduleDraw(); });
showPickWeight();

// Generation playback: the slider shows the flights up to a generation; Play steps through all.
let playTimer = null;
$('gen-slider').addEventListener('input', (ev) => {
  stopPlayback();
  const g = Number(ev.target.value);
  state.shownGeneration = g >= Number(ev.target.max) ? null : g;
  draw();
});
function stopPlayback() {
  if (playTimer) clearInterval(playTimer);
  playTimer = null;
  $('play').textContent = '▶ Play';
}
$('play').addEventListener('click', () => {
  if (playTimer) { stopPlayback(); return; }
  const newest = Number($('gen-slider').max);
  state.shownGeneration = 0;
  $('play').textContent = '❚❚ Pause';
  draw();
  playTimer = setInterval(() => {
    if (state.shownGeneration >= newest) {
      state.shownGeneration = null;
      stopPlayback();
    } else {
      state.shownGeneration += 1;
    }
      draw();
  }, 800);
});

// Fronts of other studies (Fig. 3).
async function fillCompareSelect() {
  const select = $('compare-select');
  try {
    const studies = await api('GET', '/api/studies');
    const others = studies.filter((s) => s.id !== studyId);
    select.innerHTML = others.map((s) => `<option value="${s.id}">#${s.id} ${esc(s.name)} (${esc(s.preset)}, K=${s.k ?? '?'})</option>`).join('');
    if (others.length === 0) select.innerHTML = '<option disabled>no other study in this database</option>';
    select.dataset.studies = JSON.stringify(others.map((s) => ({ id: s.id, name: s.name, k: s.k })));
    // /studies/{id}?compare=2,3 opens with those studies' fronts overlaid.
    const wanted = (new URLSearchParams(location.search).get('compare') ?? '').split(',').map(Number);
    let any = false;
    for (const o of select.options) {
      if (wanted.includes(Number(o.value))) { o.selected = true; any = true; }
    }
    if (any) select.dispatchEvent(new Event('change'));
  } catch (e) {
    select.innerHTML = `<option disabled>could not list studies: ${esc(e.message)}</option>`;
  }
}
$('compare-select').addEventListener('change', async (ev) => {
  const known = JSON.parse(ev.target.dataset.studies || '[]');
  const ids = [...ev.target.selectedOptions].map((o) => Number(o.value));
  for (const id of [...state.overlay.keys()]) if (!ids.includes(id)) state.overlay.delete(id);
  await Promise.all(ids.filter((id) => !state.overlay.has(id)).map(async (id) => {
    const s = known.find((x) => x.id === id);
    try {
      const front = await api('GET', `/api/studies/${id}/front`);
      state.overlay.set(id, { label: `#${id} ${s?.name ?? ''} (K=${s?.k ?? '?'})`, front });
    } catch (e) {
      $('study-error').textContent = `Could not load the front of study ${id}: ${e.message}`;
      $('study-error').hidden = false;
    }
  }));
  draw();
});

// ---- start -----------------------------------------------------------------------------------

async function start() {
  const live = $('live-status');
  const events = studyEvents(studyId, {
    onEvent,
    onStatus: (s) => { live.textContent = s === 'open' ? '● live' : s === 'reconnecting' ? 'reconnecting…' : ''; },
    // After a reconnection, refetch what may have been missed (merged by evaluation_id).
    onOpen: () => { if (state.study) loadAll().catch(() => {}); },
  });
  await events.ready;
  try {
    await loadAll();
  } catch (e) {
    $('study-error').textContent = `Could not load the study: ${e.message}`;
    $('study-error').hidden = false;
    return;
  }
  draw();
  fillCompareSelect();
}

// For the browser console and the browser test: the filter in force and a forced redraw.
window.jcStudy = {
  get filter() { return state.filter; },
  get draws() { return state.draws; },
  get evaluations() { return state.evals.size; },
  setFilter,
  redraw: () => draw(),
};

start();
