// What a browser test script needs around its checks: a `jetcodesign serve` on a database of
// its own, Debian's Chromium through playwright-core, and named checks that count.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

export const repo = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
// playwright-core is installed in web/ (web/package-lock.json) by scripts/setup-assets.sh.
const require = createRequire(join(repo, 'web', 'package.json'));
export const { chromium } = require('playwright-core');

export const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
export const CHROMIUM_ARGS = [
  '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
];

/** Named checks: each prints ok/FAIL with its detail; `summary()` is the last line printed. */
export function checks() {
  let passed = 0;
  let failed = 0;
  return {
    check(name, ok, detail = '') {
      if (ok) passed += 1;
      else failed += 1;
      console.log(`${ok ? 'ok  ' : 'FAIL'} ${name}${detail ? `: ${detail}` : ''}`);
      return ok;
    },
    summary: () => `${passed} passed, ${failed} failed`,
    success: () => failed === 0 && passed > 0,
  };
}

/** Starts `binary serve` on a free port and database `db`; resolves with {child, url} once it prints its URL. */
export function startServer(binary, db, extra = []) {
  return new Promise((resolveStart, reject) => {
    const child = spawn(binary, ['serve', '--port', '0', '--db', db, ...extra], {
      cwd: repo, stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RUST_BACKTRACE: '1' },
    });
    let output = '';
    const timer = setTimeout(() => reject(new Error(`server printed no URL in 60 s:\n${output}`)), 60000);
    const onData = (chunk) => {
      output += chunk;
      process.stdout.write(`[serve] ${chunk}`);
      const m = output.match(/http:\/\/127\.0\.0\.1:(\d+)\/?/);
      if (m && Number(m[1]) > 0) {
        clearTimeout(timer);
        resolveStart({ child, url: `http://127.0.0.1:${m[1]}` });
      }
    };
    child.stdout.on('data', onData);
    child.stderr.on('data', onData);
    child.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`server exited with ${code} before serving:\n${output}`));
    });
  });
}

/** Stops a server started by `startServer` (Ctrl-C, then a kill after 10 s). */
export function stopServer(child) {
  return new Promise((done) => {
    if (child.exitCode !== null) {
      done();
      return;
    }
    const t = setTimeout(() => { child.kill('SIGKILL'); done(); }, 10000);
    child.on('exit', () => { clearTimeout(t); done(); });
    child.kill('SIGINT');
  });
}

/**
 * Runs a script's `run` under a deadline, then prints the summary of its checks and exits: 0 only
 * when every check passed. An exception is a failed check; at the deadline the server that
 * `server()` returns (if any) is killed and the script fails.
 */
export async function runChecked(run, { timeoutMs, check, summary, success, server }) {
  const deadline = setTimeout(() => {
    check('browser test finished in time', false, `${timeoutMs / 1000} s`);
    console.log(summary());
    server()?.kill('SIGKILL');
    process.exit(1);
  }, timeoutMs);
  try {
    await run();
  } catch (e) {
    check('browser test ran to the end', false, e.stack ?? String(e));
  }
  clearTimeout(deadline);
  console.log(summary());
  process.exit(success() ? 0 : 1);
}
