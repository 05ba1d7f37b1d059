// The selected point: design (paper Table III), cluster, weights, objectives, diagnostics,
// downloads, the meshcat replay (web/src/replay.js) and the flight's time series. A pinned
// point is replayed together with the selected one on one clock; so is a stress test's scenario
// with its nominal flight (web/src/stress.js).
import { api, esc, fmtNum } from './api.js';
import { PLOT_CONFIG, comFigure, jetsFigure, timeCursor } from './charts.js';
import { createRobustBox } from './robust.js';
import { createStress } from './stress.js';

const $ = (id) => document.getElementById(id);

function kvRows(pairs) {
  return pairs.map(([k, v, title]) => `<tr${title ? ` title="${esc(title)}"` : ''}><td>${esc(k)}</td><td>${v}</td></tr>`).join('');
}

/** Flattens the diagnostics object into "a.b" → value rows (numbers formatted). */
export function diagnosticsRows(diag, prefix = '') {
  if (diag === null || diag === undefined) return [];
  if (typeof diag !== 'object' || Array.isArray(diag)) {
    const v = Array.isArray(diag) ? diag.map((x) => (typeof x === 'number' ? fmtNum(x) : x)).join(', ')
      : typeof diag === 'number' ? fmtNum(diag) : String(diag);
    return [[prefix || 'value', esc(v)]];
  }
  return Object.entries(diag).flatMap(([k, v]) => diagnosticsRows(v, prefix ? `${prefix}.${k}` : k));
}

/**
 * Builds the detail panel controller. `onPinChange(evalId|null)` tells the page what is pinned;
 * `onStress(traces|null)` hands it the selected point's scenario cloud.
 */
export function createDetail({ studyId, page, onPinChange, onStress = () => {} }) {
  let current = null;
  let pinned = null;
  /** A stress test's scenario replayed instead of the pin: {query, k} of the current point. */
  let scenarioReplay = null;
  const stress = createStress({
    studyId,
    onCloud: onStress,
    onReplay: (query, k) => {
      scenarioReplay = { query, k };
      loadFlight();
    },
  });
  // A robust study's scenario replayed beside the nominal flight, as a stress test's is.
  const robustBox = createRobustBox({
    studyId,
    onReplay: (query, k) => {
      scenarioReplay = { query, k };
      loadFlight();
    },
  });
  let replay = null;
  let replayModule = null;
  let loadSeq = 0;
  /** Time series data of the loaded runs (selected first, pinned second). */
  let runs = [];

  async function replayViewer() {
    if (!replayModule) replayModule = await import('./replay.js');
    if (!replay) {
      replay = replayModule.createReplay($('replay-viewer'), {
        controls: $('replay-controls'),
        onTime: (t) => moveCursor(t),
      });
      // Reachable from the browser console and the browser test (e.g. to hide /replay/robot).
      window.jcReplay = replay;
    }
    return replay;
  }

  let cursorTime = null;
  let cursorTimer = null;
  /** The replay clock as a vertical line on the time series, at most 10 redraws a second. */
  function moveCursor(t) {
    cursorTime = t;
    if (cursorTimer) return;
    cursorTimer = setTimeout(() => {
      cursorTimer = null;
      const shape = timeCursor(cursorTime);
      for (const id of ['ts-com', 'ts-thrust', 'ts-throttle']) {
        if ($(id).classList.contains('js-plotly-plot')) Plotly.relayout(id, { shapes: shape });
      }
    }, 100);
  }

  function showInfo(e, study, design) {
    $('detail-empty').hidden = true;
    $('detail-body').hidden = false;
    $('detail-title').textContent = `Evaluation ${e.evaluation_id} · design ${e.design_id}`;
    const params = design?.params ?? {};
    $('detail-params').innerHTML = kvRows(page.params.map((p) => [p.label, fmtNum(params[p.name]), p.description]));
    const rep = (study.representatives ?? []).find((r) => r.cluster === e.cluster);
    const size = design?.cluster_size ?? rep?.cluster_size;
    $('detail-cluster').textContent = `Representative of cluster ${e.cluster}`
      + (size !== undefined ? ` (${size} designs sampled in it)` : '')
      + `; generation ${e.generation}, individual ${e.index}.`;
    const spread = design?.spread ?? rep?.spread;
    $('detail-spread').innerHTML = spread
      ? kvRows(page.params.map((p) => {
        const s = spread.find((x) => x.name === p.name);
        return [p.label, s ? `${fmtNum(s.mean, 3)} ± ${fmtNum(s.std, 3)} (${fmtNum(s.min)}–${fmtNum(s.max)})` : '–',
          `${p.description}: within cluster ${e.cluster}`];
      }))
      : '<tr><td class="muted">not stored for this study</td><td></td></tr>';
    $('detail-design').innerHTML = design ? kvRows([
      ['mass [kg]', fmtNum(design.mass_kg)],
      ['CoM at home [m]', design.com_m.map((x) => fmtNum(x, 3)).join(', ')],
      ['jetpack bracket safety factor', fmtNum(design.screening?.bracket_safety_factor, 3)],
      ['forearm safety factor', fmtNum(design.screening?.forearm_safety_factor, 3)],
      ['min clearance [mm]', fmtNum(design.screening?.min_clearance_mm, 3)],
      ['flights of this design in the study', String(design.evaluations ?? '–')],
    ]) : '<tr><td class="muted">loading the design…</td><td></td></tr>';
    $('detail-weights').innerHTML = kvRows(page.weights.map((n) => [n, fmtNum(e.weights[n])]));
    $('detail-objectives').innerHTML = e.feasible
      ? kvRows([
        ['MSE_total [m²]', fmtNum(e.mse_total_m2)],
        ['E [J]', fmtNum(e.energy_j)],
        ['on the front', e.on_front ? 'yes' : 'no'],
        ['flight wall time [s]', fmtNum(e.wall_s)],
      ])
      : e.pruned ? kvRows([
        ['pruned', `after ${fmtNum(e.pruned.flown_s, 3)} s: dominated by every parent, could not survive`],
        ['MSE_total lower bound [m²]', fmtNum(e.pruned.mse_total_m2)],
        ['E lower bound [J]', fmtNum(e.pruned.energy_j)],
        ['flight wall time [s]', fmtNum(e.wall_s)],
      ])
      : kvRows([
        ['feasible', '<strong>no</strong>'],
        ['reason', esc(e.failure_reason ?? '–')],
        ['violation', fmtNum(e.violation)],
        ['flight wall time [s]', fmtNum(e.wall_s)],
      ]);
    $('detail-diagnostics').innerHTML = kvRows(diagnosticsRows(e.diagnostics));
    $('download-urdf').href = `/api/studies/${studyId}/designs/${e.design_id}/urdf`;
    $('download-mjcf').href = `/api/studies/${studyId}/designs/${e.design_id}/mjcf`;
    // The hand-off bundle of this evaluation (infeasible and pruned ones too; its README says which).
    $('download-bundle').href = `/api/studies/${studyId}/evaluations/${e.evaluation_id}/bundle`;
    updatePinButton();
  }

  function updatePinButton() {
    const b = $('pin-point');
    const isPinned = pinned && current && pinned.evaluation_id === current.evaluation_id;
    b.textContent = isPinned ? 'Unpin' : 'Pin';
    b.classList.toggle('pinned', Boolean(isPinned));
    const note = $('pinned-note');
    note.hidden = !pinned;
    note.textContent = pinned
      ? (isPinned ? 'Pinned: click another point to replay both on one clock.'
        : `Comparing with pinned evaluation ${pinned.evaluation_id} (design ${pinned.design_id}), dotted in the plots.`)
      : '';
  }

  $('pin-point').addEventListener('click', () => {
    if (!current) return;
    pinned = pinned?.evaluation_id === current.evaluation_id ? null : current;
    scenarioReplay = null;
    onPinChange(pinned?.evaluation_id ?? null);
    updatePinButton();
    loadFlight();
  });

  $('download-weights').addEventListener('click', () => {
    if (!current) return;
    const blob = new Blob([JSON.stringify(current.weights, null, 2)], { type: 'application/json' });
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = `study${studyId}-eval${current.evaluation_id}-weights.json`;
    a.click();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  });

  /** Flies (on the server, cached) and shows the replay and time series of current (+ pinned). */
  async function loadFlight() {
    const seq = ++loadSeq;
    const section = $('replay-section');
    section.hidden = false;
    const status = $('replay-status');
    // A scenario of the stress test is compared with its own nominal flight, as a pin would be.
    const sc = scenarioReplay;
    const others = sc ? [current] : pinned && pinned.evaluation_id !== current.evaluation_id ? [pinned] : [];
    const list = [current, ...others];
    const queries = sc ? [`${sc.query}&scenario=${sc.k}`, ''] : list.map(() => '');
    const labels = sc ? [`scenario ${sc.k}`, `nominal ${current.evaluation_id}`]
      : list.map((e, i) => (i === 0 ? `eval ${e.evaluation_id}` : `pinned ${e.evaluation_id}`));
    delete section.dataset.scenario;
    status.textContent = sc ? `flying scenario ${sc.k}…` : 'flying the replay…';
    try {
      const data = await Promise.all(list.map((e, i) => api('GET', `/api/studies/${studyId}/evaluations/${e.evaluation_id}/replay${queries[i] ? `?${queries[i]}` : ''}`)));
      if (seq !== loadSeq) return;
      runs = data.map((d, i) => ({ ...d, label: labels[i] }));
      drawSeries();
      const viewer = await replayViewer();
      if (seq !== loadSeq) return;
      await viewer.load(studyId, list.map((e, i) => ({ id: e.evaluation_id, query: queries[i] })));
      if (seq !== loadSeq) return;
      if (sc) {
        const flown = data[0].scenario;
        section.dataset.scenario = String(flown.index);
        status.textContent = `scenario ${flown.index} of ${flown.set} × ${flown.count} (seed ${flown.seed})`
          + `${flown.feasible ? '' : `, failed: ${flown.failure_reason}`}, with the nominal evaluation ${current.evaluation_id} (ghosted) on one clock`;
      } else {
        status.textContent = others.length ? `evaluation ${current.evaluation_id} with pinned ${pinned.evaluation_id} (ghosted) on one clock`
          : `evaluation ${current.evaluation_id}`;
      }
    } catch (e) {
      if (seq === loadSeq) status.textContent = `Could not load the replay: ${e.message}`;
    }
  }

  function drawSeries() {
    if (runs.length === 0 || runs[0].samples.length === 0) return;
    const com = comFigure(runs);
    Plotly.react('ts-com', com.data, com.layout, PLOT_CONFIG);
    const thrust = jetsFigure(runs[0], 'thrusts_n', 'Thrust per jet', 'thrust [N]');
    Plotly.react('ts-thrust', thrust.data, thrust.layout, PLOT_CONFIG);
    const throttle = jetsFigure(runs[0], 'throttles_pct', 'Throttle per jet', 'throttle [%]');
    Plotly.react('ts-throttle', throttle.data, throttle.layout, PLOT_CONFIG);
  }

  return {
    /** Shows evaluation `e` of `study` (the GET /api/studies/{id} object). */
    async show(e, study) {
      if (current?.evaluation_id !== e.evaluation_id) scenarioReplay = null;
      current = e;
      stress.show(e);
      robustBox.show(e, study);
      showInfo(e, study, null);
      loadFlight();
      try {
        const design = await api('GET', `/api/studies/${studyId}/designs/${e.design_id}`);
        if (current === e) showInfo(e, study, design);
      } catch (err) {
        if (current === e) $('detail-cluster').textContent = `Could not load design ${e.design_id}: ${err.message}`;
      }
    },
  };
}
