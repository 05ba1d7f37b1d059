// Browser test of robust studies on the dashboard: a real `jetcodesign serve` on a fresh
// database, driven by Debian's Chromium (headless, through playwright-core).
//
//   node tests/browser/robust.mjs PATH/TO/jetcodesign
//
// Run by tests/it/browser.rs. From the new-study form: N = 0 is refused with the server's own
// message under the N field; then a tiny robust study (CVaR α 0.5 over N = 2 scenarios of `lab`,
// 8 flights of 2 scenarios each on `short`) starts and finishes. The Pareto view draws one pair
// of whiskers per robust point whose ends are the API's per-objective min and max (on log and
// linear axes, and under a filter only for the points that pass it); the detail panel of a
// point lists its N scenarios as GET …/evaluations/{eid} does, and a row's Replay flies that
// scenario beside the nominal flight, with the outcome the study stored for it. Screenshots go
// to artifacts/browser-robust/. The last line is "N passed, N failed"; the exit code is non-zero
// on any failure.
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

import { CHROMIUM, CHROMIUM_ARGS, checks, chromium, repo, runChecked, startServer, stopServer } from './harness.mjs';

const ARTIFACTS = join(repo, 'artifacts', 'browser-robust');
const TOTAL_TIMEOUT_MS = 6 * 60 * 1000;
const N = 2;
// Scenario seed 3: of this study's 8 evaluations some fly both scenarios (whiskers of some
// length), some fly one of the two (tolerated by max failure 0.5).
const SCENARIO_SEED = 3;
/** Relative tolerance of a drawn number against the API's (both are the stored f64). */
const REL = 1e-9;

const binary = process.argv[2];
if (!binary) {
  console.error('usage: node tests/browser/robust.mjs PATH/TO/jetcodesign');
  process.exit(2);
}
const { check, summary, success } = checks();
let server = null;

const close = (a, b) => Number.isFinite(a) && Number.isFinite(b)
  && Math.abs(a - b) <= REL * Math.max(Math.abs(a), Math.abs(b));

/** The form's values besides the robust ones: the smallest study it allows on `short`. */
const STUDY = {
  preset: 'paper-50', k: 3, design_count: 50, population: 4, generations: 1, track: 'short', mpc_period_ms: 10, seed: 3,
};

async function fillForm(page, values) {
  await page.selectOption('#f-preset', values.preset);
  await page.selectOption('#f-track', values.track);
  for (const [name, value] of Object.entries(values)) {
    if (name === 'preset' || name === 'track') continue;
    await page.fill(`#new-study [name="${name}"]`, String(value));
  }
}

/** The whisker traces of the Pareto view: {id: {x: [lo, hi], y: [lo, hi], at: [mse, e]}} and the drawn ids. */
async function whiskers(page, name = 'scenario range') {
  return page.evaluate((traceName) => {
    const gd = document.getElementById('pareto-plot');
    const t = gd.data.find((d) => d.meta === traceName);
    const out = {};
    if (!t) return { byId: null, feasible: [...gd.data[0].customdata], xaxis: gd.layout.xaxis.type };
    for (let i = 0; i < t.x.length; i += 6) {
      const id = t.customdata[i];
      // A horizontal segment (MSE_total min–max at E), then a vertical one (E min–max at MSE_total).
      out[id] = {
        x: [t.x[i], t.x[i + 1]], y: [t.y[i + 3], t.y[i + 4]], at: [t.x[i + 3], t.y[i]],
        flat: t.y[i] === t.y[i + 1] && t.x[i + 3] === t.x[i + 4], ids: [t.customdata[i + 1], t.customdata[i + 3], t.customdata[i + 4]],
      };
    }
    return { byId: out, segments: t.x.length / 3, feasible: [...gd.data[0].customdata], xaxis: gd.layout.xaxis.type };
  }, name);
}

/** Checks the drawn whiskers against the API's rows `evals` (those drawn: `ids`). */
function checkWhiskers(label, drawn, evals, ids) {
  const robust = evals.filter((e) => ids.includes(e.evaluation_id) && e.scenario_range?.mse_total_m2);
  const drawnIds = Object.keys(drawn.byId ?? {}).map(Number).sort((a, b) => a - b);
  check(`${label}: one pair of whiskers per robust point drawn`,
    drawn.byId !== null && drawn.segments === 2 * robust.length
      && JSON.stringify(drawnIds) === JSON.stringify(robust.map((e) => e.evaluation_id).sort((a, b) => a - b)),
    `${drawnIds.length} drawn (${drawn.segments} segments), ${robust.length} robust points`);
  const bad = robust.filter((e) => {
    const w = drawn.byId?.[e.evaluation_id];
    const r = e.scenario_range;
    return !w || !w.flat || !w.ids.every((x) => x === e.evaluation_id)
      || !close(w.x[0], r.mse_total_m2[0]) || !close(w.x[1], r.mse_total_m2[1])
      || !close(w.y[0], r.energy_j[0]) || !close(w.y[1], r.energy_j[1])
      || !close(w.at[0], e.mse_total_m2) || !close(w.at[1], e.energy_j);
  });
  check(`${label}: the whiskers' ends are the API's min and max (rel ${REL}) through the point`, bad.length === 0,
    bad.map((e) => `${e.evaluation_id}: ${JSON.stringify(drawn.byId?.[e.evaluation_id])} vs ${JSON.stringify(e.scenario_range)}`).join('; '));
}

async function run() {
  rmSync(ARTIFACTS, { recursive: true, force: true });
  mkdirSync(ARTIFACTS, { recursive: true });
  const work = mkdtempSync(join(tmpdir(), 'jc-browser-robust-'));
  const { child, url } = await startServer(binary, join(work, 'studies.db'));
  server = child;
  const get = async (path) => (await fetch(`${url}${path}`)).json();
  let context;
  try {
    context = await chromium.launchPersistentContext(join(work, 'profile'), {
      executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS, viewport: { width: 1500, height: 1100 },
    });
    const page = context.pages()[0] ?? await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    // The N = 0 step answers 422 on purpose; any other console error counts.
    page.on('console', (m) => {
      if (m.type() === 'error' && !/status of 422/.test(m.text())) errors.push(m.text());
    });
    page.setDefaultTimeout(60000);

    // 1. The form's robust section: off by default, the server's sets offered.
    await page.goto(`${url}/`);
    await page.waitForSelector('#studies tbody tr');
    check('the robust section is off by default',
      !(await page.isChecked('#f-robust')) && await page.isHidden('#robust-fields'));
    await page.check('#f-robust');
    const offered = (await get('/api/flight-options')).scenario_sets.map((s) => s.name);
    await page.waitForFunction((n) => document.querySelectorAll('#f-scenarios option').length === n, offered.length);
    const sets = await page.$$eval('#f-scenarios option', (os) => os.map((o) => o.value));
    check('the scenario set select offers the server\'s sets', JSON.stringify(sets) === JSON.stringify(offered) && sets.includes('lab'),
      `${JSON.stringify(sets)} vs ${JSON.stringify(offered)}`);

    // 2. N = 0: the server's message under the N field.
    await fillForm(page, STUDY);
    await page.selectOption('#f-scenarios', 'lab');
    await page.selectOption('#f-statistic', 'cvar');
    await page.fill('#f-cvar-alpha', '0.5');
    await page.fill('#f-max-failure', '0.5');
    await page.fill('#f-scenario-seed', String(SCENARIO_SEED));
    await page.fill('#f-scenario-count', '0');
    await page.click('#create-study');
    await page.waitForFunction(() => document.querySelector('.field-error[data-for="scenario_count"]').textContent !== '');
    const shown = await page.textContent('.field-error[data-for="scenario_count"]');
    const refused = await fetch(`${url}/api/studies`, {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ ...STUDY, robust: 'cvar:0.5', scenarios: 'lab', scenario_count: 0, max_failure: 0.5, scenario_seed: SCENARIO_SEED }),
    });
    const refusal = await refused.json();
    check('N = 0 is refused by the server naming scenario_count', refused.status === 422 && refusal.field === 'scenario_count',
      `${refused.status} ${JSON.stringify(refusal)}`);
    check('the server\'s message shows under the N field', shown === refusal.error && /1 to 1024/.test(shown), JSON.stringify(shown));
    check('no other field shows an error', (await page.$$eval('.field-error', (ps) => ps.filter((p) => p.textContent !== '').map((p) => p.dataset.for)))
      .join() === 'scenario_count');
    check('nothing was created', (await get('/api/studies')).length === 0);
    await page.screenshot({ path: join(ARTIFACTS, '1-form-error.png'), fullPage: true });

    // 3. N = 2: the robust study starts and finishes.
    await page.fill('#f-scenario-count', String(N));
    await Promise.all([page.waitForURL(/\/studies\/\d+$/), page.click('#create-study')]);
    const id = Number(page.url().match(/\/studies\/(\d+)$/)[1]);
    const robust = (await get(`/api/studies/${id}`)).config.robust;
    check('the study is robust with the form\'s settings', robust?.statistic === 'cvar:0.5' && robust.scenario_count === N
      && robust.scenarios === 'lab' && robust.scenario_seed === SCENARIO_SEED && robust.max_failure === 0.5, JSON.stringify(robust)?.slice(0, 300));
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'finished', null, { timeout: 240000 });
    await page.waitForTimeout(800);
    const evals = await get(`/api/studies/${id}/evaluations`);
    const robustPoints = evals.filter((e) => e.feasible && e.scenario_range?.mse_total_m2);
    check('every evaluation lists N scenarios and its range', evals.length > 0 && evals.every((e) => e.scenarios?.length === N
      && e.scenario_range.flown + e.scenario_range.failed === N), `${evals.length} evaluations`);
    check('some points flew (the whisker checks are not empty)', robustPoints.length > 0,
      `${robustPoints.length} of ${evals.length} feasible with a range`);
    const help = await page.textContent('#robust-help');
    check('the help says what the whiskers are', /min–max over those scenarios/.test(help) && help.includes('CVaR at α = 0.5')
      && help.includes(`${N} scenarios of set lab`), help);

    // 4. Whiskers on log axes, on linear ones, and under a filter.
    let drawn = await whiskers(page);
    check('the axes are log by default', drawn.xaxis === 'log', drawn.xaxis);
    checkWhiskers('log axes', drawn, evals, drawn.feasible);
    const spread = Object.values(drawn.byId ?? {}).filter((w) => w.x[1] > w.x[0] && w.y[1] > w.y[0]).length;
    check('some whiskers span a range (points whose two scenarios both flew)',
      spread > 0 && spread === robustPoints.filter((e) => e.scenario_range.flown === N).length,
      `${spread} of ${robustPoints.length}`);
    await page.screenshot({ path: join(ARTIFACTS, '2-whiskers.png'), fullPage: true });
    await page.uncheck('#log-axes');
    await page.waitForFunction(() => document.getElementById('pareto-plot').layout.xaxis.type === 'linear');
    drawn = await whiskers(page);
    checkWhiskers('linear axes', drawn, evals, drawn.feasible);
    await page.check('#log-axes');
    await page.waitForFunction(() => document.getElementById('pareto-plot').layout.xaxis.type === 'log');
    // A range keeping the points with MSE_total up to the median of the robust points.
    const sorted = robustPoints.map((e) => e.mse_total_m2).sort((a, b) => a - b);
    const cut = sorted[Math.floor((sorted.length - 1) / 2)];
    await page.evaluate((hi) => window.jcStudy.setFilter({ ...window.jcStudy.filter, ranges: { mse_total_m2: [[0, hi]] } }), cut);
    await page.waitForFunction(() => document.getElementById('pareto-plot').data[0].customdata.length > 0
      && new URLSearchParams(location.search).has('mse_total_m2'));
    drawn = await whiskers(page);
    const kept = evals.filter((e) => e.feasible && e.mse_total_m2 <= cut).map((e) => e.evaluation_id);
    check('the filter keeps the points it should', JSON.stringify([...drawn.feasible].sort((a, b) => a - b)) === JSON.stringify(kept.sort((a, b) => a - b)),
      `${JSON.stringify(drawn.feasible)} vs ${JSON.stringify(kept)}`);
    checkWhiskers('under a filter', drawn, evals, drawn.feasible);
    await page.evaluate(() => window.jcStudy.setFilter({ ...window.jcStudy.filter, ranges: {} }));

    // 5. A point's scenarios in the detail panel, as the API lists them.
    const onFront = robustPoints.find((e) => e.on_front) ?? robustPoints[0];
    const eid = onFront.evaluation_id;
    await page.waitForSelector(`#front-table tbody tr[data-eval="${eid}"]`);
    await page.click(`#front-table tbody tr[data-eval="${eid}"]`);
    await page.waitForFunction((e) => document.getElementById('robust-box').dataset.evaluation === String(e), eid);
    const one = await get(`/api/studies/${id}/evaluations/${eid}`);
    const rows = await page.$$eval('#robust-table tbody tr[data-scenario]', (trs) => trs.map((r) => ({
      scenario: Number(r.dataset.scenario), feasible: r.dataset.feasible === 'true',
      mse: r.dataset.mse === '' ? null : Number(r.dataset.mse), energy: r.dataset.energy === '' ? null : Number(r.dataset.energy),
      violation: Number(r.dataset.violation), reason: r.querySelector('td.reason').textContent,
      shown: [...r.querySelectorAll('td')].map((td) => td.textContent.trim()),
    })));
    check(`the scenario table has N = ${N} rows`, rows.length === N && one.scenarios.length === N, `${rows.length} rows`);
    const mismatched = one.scenarios.filter((s, i) => {
      const r = rows[i];
      const [mse, energy] = s.objectives ?? [null, null];
      const same = (a, b) => (a === null ? b === null : close(a, b));
      return !r || r.scenario !== s.scenario || r.feasible !== s.feasible || !same(mse, r.mse) || !same(energy, r.energy)
        || !(r.violation === s.violation || close(r.violation, s.violation)) || r.reason !== (s.failure_reason ?? '–')
        || r.shown[1] !== (s.feasible ? 'flew' : 'failed');
    });
    check('the table\'s numbers are the API\'s scenarios', mismatched.length === 0,
      `${JSON.stringify(rows.map((r) => r.shown))} vs ${JSON.stringify(one.scenarios)}`);
    const head = await page.textContent('#robust-summary');
    check('the statistic and the set are named above the table', head.includes('CVaR at α = 0.5') && head.includes(`${N} scenarios of set lab`)
      && head.includes(`scenario seed ${SCENARIO_SEED}`), head);
    // The selection redraws the Pareto view (at most every 400 ms).
    await page.waitForFunction((e) => (document.getElementById('pareto-plot').data ?? [])
      .some((t) => t.meta === 'selected scenario range' && t.customdata.includes(e)), eid, { timeout: 10000 }).catch(() => {});
    const selected = await whiskers(page, 'selected scenario range');
    check('the selected point\'s whiskers are drawn in its colour',
      JSON.stringify(Object.keys(selected.byId ?? {}).map(Number)) === JSON.stringify([eid]), JSON.stringify(selected.byId));

    // 6. Replay a scenario: it flies beside the nominal flight, with the outcome the study stored.
    const k = one.scenarios.find((s) => s.feasible)?.scenario ?? 0;
    await page.click(`#robust-table button[data-replay="${k}"]`);
    await page.waitForFunction((kk) => document.getElementById('replay-section').dataset.scenario === String(kk), k, { timeout: 120000 });
    const status = await page.textContent('#replay-status');
    check('the replay flies the scenario of the study\'s draw', status.includes(`scenario ${k} of lab × ${N} (seed ${SCENARIO_SEED})`)
      && status.includes(`nominal evaluation ${eid}`), status);
    const series = await page.evaluate(() => document.getElementById('ts-com').data?.map((t) => t.name) ?? []);
    check('the time series show the scenario and the nominal flight',
      series.some((n) => /scenario/.test(n)) && series.some((n) => /nominal/.test(n)), JSON.stringify(series));
    const replayed = await get(`/api/studies/${id}/evaluations/${eid}/replay?scenarios=lab&count=${N}&seed=${SCENARIO_SEED}&scenario=${k}`);
    const stored = one.scenarios[k];
    check('the replayed scenario has the outcome the study stored', replayed.scenario?.feasible === stored.feasible
      && (!stored.feasible || (close(replayed.scenario.mse_total_m2, stored.objectives[0]) && close(replayed.scenario.energy_j, stored.objectives[1]))),
      `${JSON.stringify(replayed.scenario)} vs ${JSON.stringify(stored)}`);
    await page.waitForFunction(() => document.querySelectorAll('#replay-viewer canvas').length > 0, null, { timeout: 60000 });
    check('the replay viewer has its canvas', true);
    await page.screenshot({ path: join(ARTIFACTS, '3-scenario-replay.png'), fullPage: true });
    check('no script errors on the page', errors.length === 0, errors.join(' | '));
  } finally {
    await context?.close().catch(() => {});
    await stopServer(child);
    rmSync(work, { recursive: true, force: true });
  }
}

await runChecked(run, { timeoutMs: TOTAL_TIMEOUT_MS, check, summary, success, server: () => server });
