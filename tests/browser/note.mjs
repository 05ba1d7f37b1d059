// Browser test of a study's note and its stop rule on the dashboard: a real `jetcodesign serve`
// on a database holding one tiny study its stop rule finished early (8 flights on `short`),
// driven by Debian's Chromium (headless, through playwright-core).
//
//   node tests/browser/note.mjs PATH/TO/jetcodesign
//
// Run by tests/it/browser.rs. Checks that the study page and the list show why the study
// finished early; that a note holding markup, saved from the study page, shows exactly as typed
// (its textContent is the typed string, no element or script is created from it) on the page,
// after a reload and in the list; and that a bad stop rule in the new-study form is reported
// under its field. Screenshots go to artifacts/browser-note/. The last line is
// "N passed, N failed"; the exit code is non-zero on any failure.
import { spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

import { CHROMIUM, CHROMIUM_ARGS, checks, chromium, repo, runChecked, startServer, stopServer } from './harness.mjs';

const ARTIFACTS = join(repo, 'artifacts', 'browser-note');
const TOTAL_TIMEOUT_MS = 4 * 60 * 1000;
// Typed into the note box: markup that must stay text, quotes, and a line break.
const NOTE = '<script>alert(1)</script> <b>bold?</b> <img src=x onerror="alert(2)"> & "quoted"\nline 2';

const binary = process.argv[2];
if (!binary) {
  console.error('usage: node tests/browser/note.mjs PATH/TO/jetcodesign');
  process.exit(2);
}

let server = null;
const { check, summary, success } = checks();

/** Runs the binary to its end; resolves with {code, output}. */
function runBinary(args) {
  return new Promise((resolveRun) => {
    const child = spawn(binary, args, { cwd: repo, stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RAYON_NUM_THREADS: '2' } });
    let output = '';
    child.stdout.on('data', (c) => { output += c; });
    child.stderr.on('data', (c) => { output += c; });
    child.on('exit', (code) => resolveRun({ code, output }));
  });
}

/** What the note left in the page: script and markup elements that carry its text. */
async function injected(page) {
  return page.evaluate(() => ({
    scripts: [...document.querySelectorAll('script')].filter((s) => s.textContent.includes('alert')).length,
    images: document.querySelectorAll('img[src="x"]').length,
    bold: [...document.querySelectorAll('b')].filter((b) => b.textContent.includes('bold?')).length,
  }));
}

async function run() {
  rmSync(ARTIFACTS, { recursive: true, force: true });
  mkdirSync(ARTIFACTS, { recursive: true });
  const work = mkdtempSync(join(tmpdir(), 'jc-browser-note-'));
  const db = join(work, 'studies.db');
  // 8 flights: generation 1 raises the hypervolume by less than 50 %, so the rule 1:0.5
  // finishes the study after it, 2 generations before its planned end.
  const created = await runBinary(['study', 'run', '--preset', 'paper-50', '--k', '3', '--design-count', '50',
    '--population', '4', '--generations', '3', '--track', 'short', '--mpc-period-ms', '10', '--seed', '3',
    '--stop-when-stalled', '1:0.5', '--db', db]);
  check('the study finishes early from the command line', created.code === 0 && /finished early: stalled/.test(created.output),
    created.output.slice(-400));
  const { child, url } = await startServer(binary, db);
  server = child;
  let context;
  try {
    context = await chromium.launchPersistentContext(join(work, 'profile'), {
      executablePath: CHROMIUM, headless: true, args: CHROMIUM_ARGS, viewport: { width: 1400, height: 1000 },
    });
    const page = context.pages()[0] ?? await context.newPage();
    const errors = [];
    const dialogs = [];
    page.on('pageerror', (e) => errors.push(e.message));
    // The form's validation step answers 422 on purpose; any other console error counts.
    page.on('console', (m) => {
      if (m.type() === 'error' && !/status of 422/.test(m.text())) errors.push(m.text());
    });
    page.on('dialog', (d) => { dialogs.push(d.message()); d.dismiss(); });
    page.setDefaultTimeout(30000);
    const apiStudy = async () => (await fetch(`${url}/api/studies/1`)).json();

    // 1. The study page says why it finished early, and what its stop rule is.
    const study = await apiStudy();
    await page.goto(`${url}/studies/1`);
    await page.waitForFunction(() => document.getElementById('state-badge').textContent === 'finished');
    const reason = await page.textContent('#finish-reason');
    check('the study page shows the stored reason', study.finish_reason && reason === `Finished early: ${study.finish_reason}`,
      JSON.stringify(reason));
    const rule = await page.textContent('#stop-rule');
    check('the study page shows the stop rule', rule.startsWith('Stop rule 1:0.5:'), JSON.stringify(rule));

    // 2. A note with markup, saved from the study page: text as typed, nothing injected.
    await page.click('#note-section summary');
    await page.fill('#note-text', NOTE);
    await page.click('#save-note');
    await page.waitForFunction(() => document.getElementById('note-status').textContent === 'saved');
    check('the note is saved over the API as typed', (await apiStudy()).note === NOTE);
    const shown = await page.textContent('#note-view');
    check('the study page shows the note verbatim', shown === NOTE, JSON.stringify(shown));
    let left = await injected(page);
    check('the note creates no element on the study page', left.scripts + left.images + left.bold === 0, JSON.stringify(left));
    await page.screenshot({ path: join(ARTIFACTS, '1-study-note.png'), fullPage: true });
    await page.reload();
    await page.waitForFunction((n) => document.getElementById('note-view').textContent === n, NOTE);
    const boxed = await page.$eval('#note-text', (el) => el.value);
    check('after a reload the note shows verbatim and fills the box', boxed === NOTE, JSON.stringify(boxed));
    left = await injected(page);
    check('the reloaded page creates no element from the note', left.scripts + left.images + left.bold === 0, JSON.stringify(left));

    // 3. The list: the note as text, the state with its early finish.
    await page.goto(`${url}/`);
    await page.waitForSelector('#studies tr[data-id="1"] .note');
    const listed = await page.textContent('#studies tr[data-id="1"] .note');
    check('the list shows the note verbatim', listed === NOTE, JSON.stringify(listed));
    left = await injected(page);
    check('the note creates no element in the list', left.scripts + left.images + left.bold === 0, JSON.stringify(left));
    const stalled = await page.getAttribute('#studies tr[data-id="1"] .state-note.stalled', 'title');
    check('the list marks the early finish with its reason', stalled === study.finish_reason, JSON.stringify(stalled));

    // 4. A bad stop rule in the form is reported under its field; nothing is created.
    await page.selectOption('#f-preset', 'paper-50');
    await page.selectOption('#f-track', 'short');
    for (const [name, value] of Object.entries({ k: 3, population: 4, generations: 1, design_count: 50, stop_when_stalled: '0:0.1' })) {
      await page.fill(`#new-study [name="${name}"]`, String(value));
    }
    await page.click('#create-study');
    await page.waitForFunction(() => document.querySelector('.field-error[data-for="stop_when_stalled"]').textContent !== '');
    const ruleError = await page.textContent('.field-error[data-for="stop_when_stalled"]');
    check('a bad stop rule is reported under its field', /G \(generations\) is 0/.test(ruleError), JSON.stringify(ruleError));
    const count = (await (await fetch(`${url}/api/studies`)).json()).length;
    check('the refused form created no study', count === 1, `${count} studies`);
    await page.screenshot({ path: join(ARTIFACTS, '2-list-and-form.png'), fullPage: true });
    check('no dialog was opened (no script ran from the note)', dialogs.length === 0, dialogs.join(' | '));
    check('no script errors on the pages', errors.length === 0, errors.join(' | '));
  } finally {
    await context?.close().catch(() => {});
    await stopServer(child);
    rmSync(work, { recursive: true, force: true });
  }
}

await runChecked(run, { timeoutMs: TOTAL_TIMEOUT_MS, check, summary, success, server: () => server });
