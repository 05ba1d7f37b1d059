// The stress test of the selected point (docs/api.md: POST/GET …/evaluations/{eid}/stress):
// the form (a set of the server, N, seed), progress while the server flies the scenarios, then
// the statistics, a histogram per objective, the failures with their reasons, and a scenario
// to replay beside the nominal flight (the worst by default). The scenario cloud for the Pareto
// view is built here (cloudTraces) and drawn by the study page.
import { api, esc, fmtNum } from './api.js';
import { PLOT_CONFIG } from './charts.js';

const $ = (id) => document.getElementById(id);
const POLL_MS = 400;
const OBJECTIVES = [
  { key: 'mse_total_m2', label: 'MSE_total [m²]' },
  { key: 'energy_j', label: 'E [J]' },
];

/** The query string naming a stress test's draw. */
export function drawQuery({ scenarios, count, seed }) {
  return new URLSearchParams({ scenarios, count: String(count), seed: String(seed) }).toString();
}

/**
 * The Pareto view's traces of a stress result around its nominal point `e`: one line from the
 * nominal point to each scenario that flew (one trace, segments split by nulls), then the
 * scenarios themselves (feasible ones only; failures have no objectives).
 */
export function cloudTraces(e, result) {
  const flew = result.scenarios.filter((s) => s.feasible);
  const lx = [];
  const ly = [];
  for (const s of flew) lx.push(e.mse_total_m2, s.mse_total_m2, null);
  for (const s of flew) ly.push(e.energy_j, s.energy_j, null);
  const worst = result.statistics.worst.scenario;
  return [
    {
      type: 'scatter', mode: 'lines', name: 'stress links', meta: 'stress-links', x: lx, y: ly,
      line: { color: 'rgba(220, 38, 38, 0.35)', width: 1 }, hoverinfo: 'skip', showlegend: false,
    },
    {
      type: 'scatter', mode: 'markers', name: `stress scenarios (${result.set.name}, N = ${result.set.count})`,
      meta: 'stress-cloud',
      x: flew.map((s) => s.mse_total_m2), y: flew.map((s) => s.energy_j),
      customdata: flew.map(() => null),
      text: flew.map((s) => `scenario ${s.index}${s.index === worst ? ' (worst)' : ''}<br>MSE_total ${fmtNum(s.mse_total_m2)} m²<br>E ${fmtNum(s.energy_j)} J`),
      hoverinfo: 'text',
      marker: { symbol: 'diamond', size: 8, color: flew.map((s) => (s.index === worst ? '#991b1b' : '#f87171')), line: { color: '#7f1d1d', width: 1 } },
    },
  ];
}

/** The histogram of objective `k` over the scenarios that flew, the nominal value a line. */
export function histogramFigure(result, k) {
  const { key, label } = OBJECTIVES[k];
  const values = result.scenarios.filter((s) => s.feasible).map((s) => s[key]);
  const nominal = result.nominal[key];
  return {
    data: [{ type: 'histogram', x: values, name: label, marker: { color: '#f87171', line: { color: '#7f1d1d', width: 1 } } }],
    layout: {
      margin: { l: 40, r: 10, t: 24, b: 36 }, height: 160, bargap: 0.05, showlegend: false,
      title: { text: `${label}: ${values.length} scenarios`, font: { size: 12 } },
      xaxis: { title: { text: label } }, yaxis: { title: { text: 'count' } },
      shapes: Number.isFinite(nominal) ? [{ type: 'line', xref: 'x', yref: 'paper', x0: nominal, x1: nominal, y0: 0, y1: 1, line: { color: '#111827', dash: 'dot' } }] : [],
    },
  };
}

/**
 * The stress-test box of the detail panel. `onCloud(traces|null)` hands the Pareto view its
 * cloud; `onReplay(query, k)` replays scenario k (query names the draw) beside the nominal.
 */
export function createStress({ studyId, onCloud, onReplay }) {
  let current = null;
  let seq = 0;

  async function loadSets() {
    try {
      const options = await api('GET', '/api/flight-options');
      $('stress-set').innerHTML = (options.scenario_sets ?? []).map((s) => `<option value="${esc(s.name)}" title="${esc(s.description)}${s.uses_jet_nn ? ' (flies the server\'s jet network)' : ''}">${esc(s.name)}</option>`).join('');
    } catch (e) {
      $('stress-status').textContent = `Could not list the scenario sets: ${e.message}`;
    }
  }
  loadSets();

  function render(e, result, params) {
    const st = result.statistics;
    $('stress-result').hidden = false;
    $('stress-table').innerHTML = st.objectives.map((o) => {
      const m = o.summary;
      return `<tr><td>${esc(o.name)} [${esc(o.unit)}]</td><td>nominal ${fmtNum(o.nominal)}; ${m
        ? `mean ${fmtNum(m.mean)} ± ${fmtNum(m.std)}, ${fmtNum(m.min)}–${fmtNum(m.max)}, CVaR<sub>${result.alpha}</sub> ${fmtNum(m.cvar)}`
        : 'no scenario flew'}</td></tr>`;
    }).join('') + `<tr><td>jet flown</td><td>${esc(result.jet.flown)}${result.jet.note ? ` <span class="muted small" title="${esc(result.jet.note)}">(the set asks for ${esc(result.jet.asked)})</span>` : ''}</td></tr>`;
    OBJECTIVES.forEach((_, k) => {
      const fig = histogramFigure(result, k);
      Plotly.react(`stress-hist-${k}`, fig.data, fig.layout, PLOT_CONFIG);
    });
    const fails = st.failures;
    $('stress-failures').innerHTML = `<strong>${fails.length} of ${st.scenarios} failed</strong>`
      + (fails.length ? `<ul>${fails.map((f) => `<li>scenario ${f.scenario} at t = ${fmtNum(f.at_s, 3)} s: ${esc(f.reason)}</li>`).join('')}</ul>` : '')
      + `<br><span class="muted">worst: scenario ${st.worst.scenario} (${esc(st.worst.why)})</span>`;
    $('stress-scenario').innerHTML = result.scenarios.map((s) => `<option value="${s.index}"${s.index === st.worst.scenario ? ' selected' : ''}>${s.index}${s.index === st.worst.scenario ? ' (worst)' : ''}${s.feasible ? '' : ' failed'}</option>`).join('');
    $('stress-scenario').dataset.query = drawQuery(params);
    onCloud(e.feasible ? cloudTraces(e, result) : null);
    onReplay(drawQuery(params), st.worst.scenario);
  }

  async function run() {
    if (!current) return;
    const e = current;
    const mine = ++seq;
    const params = { scenarios: $('stress-set').value || 'lab', count: Number($('stress-count').value), seed: Number($('stress-seed').value) };
    const base = `/api/studies/${studyId}/evaluations/${e.evaluation_id}/stress`;
    const status = $('stress-status');
    $('stress-result').hidden = true;
    onCloud(null);
    status.textContent = 'starting the stress test…';
    try {
      let view = await api('POST', base, params);
      while (view.state !== 'done') {
        if (mine !== seq) return;
        status.textContent = `flying: ${view.done} of ${view.total} flights (the nominal one and ${params.count} scenarios)`;
        await new Promise((r) => setTimeout(r, POLL_MS));
        view = await api('GET', `${base}?${drawQuery(params)}`);
      }
      if (mine !== seq) return;
      const kept = view.stored ? ', stored in the study database' : ', not stored (the database refused it)';
      status.textContent = `done: ${view.total} flights on set ${view.result.set.name} (sha256 ${view.result.set.sha256.slice(0, 12)}…), seed ${params.seed}${kept}`;
      status.dataset.state = 'done';
      render(e, view.result, params);
    } catch (err) {
      if (mine === seq) status.textContent = `Stress test refused: ${err.field ? `${err.field}: ` : ''}${err.message}`;
    }
  }

  $('stress-run').addEventListener('click', run);
  $('stress-replay').addEventListener('click', () => {
    const sel = $('stress-scenario');
    if (sel.dataset.query) onReplay(sel.dataset.query, Number(sel.value));
  });

  return {
    /** A new selected point: the previous stress test is put away. */
    show(e) {
      if (current?.evaluation_id === e.evaluation_id) return;
      current = e;
      seq += 1;
      $('stress-result').hidden = true;
      $('stress-status').textContent = '';
      delete $('stress-status').dataset.state;
      onCloud(null);
    },
  };
}
