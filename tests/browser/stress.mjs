// Browser test of the stress test of a selected point: a real `jetcodesign serve` on a database
// holding one tiny study (4 flights on `short`), driven by Debian's Chromium (headless, through
// playwright-core).
//
//   node tests/browser/stress.mjs PATH/TO/jetcodesign
//
// Run by tests/it/browser.rs. Selects a feasible point of the front, runs a stress test of it
// with N = 4 on the built-in set `lab`, and checks against the API's result (and that against
// `jetcodesign stress --json` on the same evaluation, which finds the result already stored):
// the result is stored in the study database (the status says so, `…/stress-results` lists
// it); the Pareto view's cloud trace draws one
// point per feasible scenario at their objectives, linked to the nominal point; one histogram
// per objective holds every scenario that flew; the failure count is shown; and the replay
// view flies the worst scenario beside the nominal. Screenshots go to artifacts/browser-stress/.
// The last line is "N passed, N failed"; the exit code is non-zero on any failure.
import { spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

import { CHROMIUM, CHROMIUM_ARGS, checks, chromium, repo, runChecked, startServer, stopServer } from './harness.mjs';

const ARTIFACTS = join(repo, 'artifacts', 'browser-stress');
const TOTAL_TIMEOUT_MS = 5 * 60 * 1000;
const N = 4;

const binary = process.argv[2];
if (!binary) {
  console.error('usage: node tests/browser/stress.mjs PATH/TO/jetcodesign');
  process.exit(2);
}
const { check, summary, success } = checks();
let server = null;

/** Runs the binary to its end; resolves with {code, stdout, output}. */
function runBinary(args) {
  return new Promise((resolveRun) => {
    const child = spawn(binary, args, { cwd: repo, stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RAYON_NUM_THREADS: '2' } });
    let stdout = '';
    let output = '';
    child.stdout.on('data', (c) => { stdout += c; output += c; });
    child.stderr.on('data', (c) => { output += c; });
    child.on('exit', (code) => resolveRun({ code, stdout, output }));
  });
}

async function run() {
  rmSync(ARTIFACTS, { recursive: true, force: true });
  mkdirSync(ARTIFACTS, { recursive: true });
  const work = mkdtempSync(join(tmpdir(), 'jc-browser-stress-'));
  const db = join(work, 'studies.db');
  const created = await runBinary(['study', 'run', '--preset', 'paper-50', '--k', '3', '--design-count', '50',
    '--population', '4', '--generations', '1', '--track', 'short', '--mpc-period-ms', '10', '--seed', '3', '--db', db]);
  check('the study runs from the command line', created.code === 0, created.code === 0 ? '' : created.output.slice(-400));
  const { child, url } = await startServer(binary, db);
  server = child;
  let context;
  try {
    context = await chromium.launchPersistentContext(join(work, 'profile'), {
      executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS, viewport: { width: 1400, height: 1100 },
    });
    const page = context.pages()[0] ?? await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    page.setDefaultTimeout(60000);

    // 1. Select a point of the front (its row in the front table).
    await page.goto(`${url}/studies/1`);
    await page.waitForSelector('#front-table tbody tr[data-eval]');
    const eid = Number(await page.getAttribute('#front-table tbody tr[data-eval]', 'data-eval'));
    await page.click(`#front-table tbody tr[data-eval="${eid}"]`);
    await page.waitForFunction(() => !document.getElementById('detail-body').hidden);
    const sets = await page.$$eval('#stress-set option', (os) => os.map((o) => o.value));
    check('the stress form offers the server\'s sets', sets.includes('lab'), JSON.stringify(sets));
    check('N defaults to 8', (await page.inputValue('#stress-count')) === '8');

    // 2. Run the stress test with N = 4; progress, then done.
    await page.fill('#stress-count', String(N));
    await page.click('#stress-run');
    await page.waitForFunction(() => document.getElementById('stress-status').dataset.state === 'done', null, { timeout: 180000 });
    const api = await (await fetch(`${url}/api/studies/1/evaluations/${eid}/stress?scenarios=lab&count=${N}&seed=1`)).json();
    check('the API has the stress test done', api.state === 'done' && api.result.scenarios.length === N, JSON.stringify(api).slice(0, 200));
    check('the finished test is stored in the study database', api.stored === true, String(api.stored));
    const statusText = await page.textContent('#stress-status');
    check('the status says the result is stored', statusText.includes('stored in the study database'), statusText);
    const listed = await (await fetch(`${url}/api/studies/1/evaluations/${eid}/stress-results`)).json();
    check('the stored tests list it', listed.length === 1 && listed[0].set.count === N
      && JSON.stringify(listed[0].summary.objectives) === JSON.stringify(api.result.statistics.objectives), JSON.stringify(listed).slice(0, 200));
    const result = api.result;
    const flew = result.scenarios.filter((s) => s.feasible);

    // The command line's stress of the same evaluation gives the same statistics.
    const cli = await runBinary(['stress', '--study', '1', '--evaluation', String(eid), '--scenarios', 'lab',
      '--scenario-count', String(N), '--json', '--db', db]);
    const cliJson = cli.code === 0 ? JSON.parse(cli.stdout) : null;
    check('jetcodesign stress --json prints the same statistics as the API',
      cliJson && JSON.stringify(cliJson.statistics) === JSON.stringify(result.statistics),
      cliJson ? `worst ${cliJson.statistics.worst.scenario}, ${cliJson.statistics.failures.length} failures` : cli.output.slice(-300));
    check('the command line finds the dashboard\'s result stored under the same key', cli.output.includes('already stored: stress result'), cli.output.slice(-300));

    // 3. The cloud on the Pareto view: one point per feasible scenario, at their objectives.
    await page.waitForFunction(() => (document.getElementById('pareto-plot').data ?? []).some((t) => t.meta === 'stress-cloud'));
    const cloud = await page.evaluate(() => {
      const data = document.getElementById('pareto-plot').data;
      const c = data.find((t) => t.meta === 'stress-cloud');
      const l = data.find((t) => t.meta === 'stress-links');
      return { x: [...c.x], y: [...c.y], lx: [...l.x], ly: [...l.y], points: document.querySelectorAll('#pareto-plot .scatterlayer .trace path.point').length };
    });
    check('the cloud trace has one point per feasible scenario', cloud.x.length === flew.length,
      `${cloud.x.length} drawn, ${flew.length} of ${N} flew`);
    check('the cloud points are the scenarios\' objectives',
      cloud.x.every((x, i) => x === flew[i].mse_total_m2 && cloud.y[i] === flew[i].energy_j), JSON.stringify(cloud.x));
    const evaluation = (await (await fetch(`${url}/api/studies/1/evaluations`)).json()).find((e) => e.evaluation_id === eid);
    check('each cloud point is linked to the nominal point',
      cloud.lx.length === 3 * flew.length && cloud.lx.filter((_, i) => i % 3 === 0).every((x) => x === evaluation.mse_total_m2)
      && cloud.ly.filter((_, i) => i % 3 === 0).every((y) => y === evaluation.energy_j), JSON.stringify(cloud.lx));
    check('the nominal of the stress is the stored flight', result.nominal.mse_total_m2 === evaluation.mse_total_m2
      && result.nominal.energy_j === evaluation.energy_j, `${result.nominal.mse_total_m2} vs ${evaluation.mse_total_m2}`);

    // 4. A histogram per objective, over every scenario that flew; the failure count.
    const hist = await page.evaluate(() => [0, 1].map((k) => document.getElementById(`stress-hist-${k}`).data?.[0]?.x?.length ?? -1));
    check('both histograms hold every scenario that flew', hist.every((n) => n === flew.length) && flew.length === result.statistics.flown,
      `${JSON.stringify(hist)}, ${flew.length} of ${N} flew`);
    check(`with ${N} scenarios flown, the histograms have N = ${N} entries`, flew.length < N || hist.every((n) => n === N), JSON.stringify(hist));
    const failures = await page.textContent('#stress-failures');
    check('the failure count is shown', failures.includes(`${result.statistics.failures.length} of ${N} failed`), failures);

    // 5. The worst scenario replays (by default) beside the nominal flight.
    const worst = result.statistics.worst.scenario;
    await page.waitForFunction(() => document.getElementById('replay-section').dataset.scenario !== undefined, null, { timeout: 120000 });
    const replayed = Number(await page.getAttribute('#replay-section', 'data-scenario'));
    check('the replay flies the worst scenario', replayed === worst, `replayed ${replayed}, worst ${worst}`);
    const status = await page.textContent('#replay-status');
    check('the replay compares it with the nominal flight', status.includes(`scenario ${worst} of lab × ${N}`) && status.includes(`nominal evaluation ${eid}`), status);
    const series = await page.evaluate(() => document.getElementById('ts-com').data?.map((t) => t.name) ?? []);
    check('the time series show the scenario and the nominal flight', series.some((n) => /scenario/.test(n)) && series.some((n) => /nominal/.test(n)), JSON.stringify(series));
    check('the scenario picker defaults to the worst', Number(await page.inputValue('#stress-scenario')) === worst);
    await page.screenshot({ path: join(ARTIFACTS, '1-stress.png'), fullPage: true });

    // 6. Another point: the cloud is put away.
    const rows = await page.$$eval('#front-table tbody tr[data-eval]', (rs) => rs.map((r) => Number(r.dataset.eval)));
    const other = rows.find((r) => r !== eid);
    if (other !== undefined) {
      await page.click(`#front-table tbody tr[data-eval="${other}"]`);
      await page.waitForFunction(() => !(document.getElementById('pareto-plot').data ?? []).some((t) => t.meta === 'stress-cloud'));
      check('selecting another point removes the cloud', true);
    }
    check('no script errors on the page', errors.length === 0, errors.join(' | '));
  } finally {
    await context?.close().catch(() => {});
    await stopServer(child);
    rmSync(work, { recursive: true, force: true });
  }
}

await runChecked(run, { timeoutMs: TOTAL_TIMEOUT_MS, check, summary, success, server: () => server });
