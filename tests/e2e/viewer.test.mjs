// The plan viewer driven as a person would: open an instance and a trace made by the CLI,
// read the result, play the animation to the end, step back, and open a bad file.
// Needs Debian's chromium (/usr/bin/chromium) and the c2t binary (C2T_BIN, or the release
// build in CARGO_TARGET_DIR). Screenshots go to tests/e2e/artifacts/.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync, spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, writeFileSync } from 'node:fs';
import { tmpdir, homedir } from 'node:os';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const root = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
const artifacts = join(root, 'tests', 'e2e', 'artifacts');
const targetDir = process.env.CARGO_TARGET_DIR || join(homedir(), '.cache', 'c2t', 'target');
const c2t = process.env.C2T_BIN || join(targetDir, 'release', 'c2t');

let server, browser, page, url, files;

before(async () => {
  mkdirSync(artifacts, { recursive: true });
  // The page is served by `c2t serve`, as the README's main command serves it.
  server = spawn(c2t, ['serve', '--port', '0', '--root', root], { stdio: ['ignore', 'pipe', 'inherit'] });
  url = await new Promise((resolve, reject) => {
    server.stdout.once('data', (line) => resolve(line.toString().trim().split(' on ').pop()));
    server.once('exit', (code) => reject(new Error(`c2t serve exited with ${code}`)));
  });

  const scratch = mkdtempSync(join(tmpdir(), 'c2t-e2e-'));
  files = { instance: join(scratch, 'instance.json'), trace: join(scratch, 'trace.json'), bad: join(scratch, 'bad.json') };
  writeFileSync(files.instance, execFileSync(c2t, ['generate', '--preset', 'T50U3', '--seed', '8'], { stdio: ['ignore', 'pipe', 'ignore'] }));
  execFileSync(c2t, ['solve', files.instance, '--trace', '--out', files.trace], { stdio: 'ignore' });
  writeFileSync(files.bad, '{"format": "c2t-instance/1", "base": ');

  browser = await chromium.launch({
    executablePath: '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--disable-gpu'],
  });
  page = await browser.newPage({ viewport: { width: 1200, height: 900 } });
  page.on('pageerror', (error) => { throw error; });
});

after(async () => {
  await browser?.close();
  server?.kill();
});

test('the viewer shows the CLI\'s plan, plays it to the end and keeps it through a bad file', async () => {
  await page.goto(url);
  await page.setInputFiles('#instance-file', files.instance);
  await page.setInputFiles('#plan-file', files.trace);
  const report = JSON.parse(execFileSync(c2t, ['validate', files.instance, files.trace, '--json']).toString());
  const expected = `ATCR ${report.metrics.atcr.toFixed(2)}%`;
  await page.waitForFunction((text) => document.getElementById('summary').textContent.includes(text), expected);
  assert.match(await page.textContent('#summary'), new RegExp(`${report.metrics.tasks_done} of 50 tasks, ${report.metrics.rounds} rounds`));

  await page.selectOption('#speed', '4');
  await page.click('#play');
  await page.waitForFunction((rounds) => document.getElementById('round-label').textContent === `Round ${rounds} of ${rounds}`, report.metrics.rounds, { timeout: 30000 });
  await page.screenshot({ path: join(artifacts, 'viewer-end.png') });
  await page.keyboard.press('ArrowLeft');
  assert.equal(await page.textContent('#round-label'), `Round ${report.metrics.rounds - 1} of ${report.metrics.rounds}`);

  await page.setInputFiles('#instance-file', files.bad);
  await page.waitForFunction(() => document.getElementById('message').textContent.includes('not valid JSON'));
  assert.ok((await page.textContent('#summary')).includes(expected), 'the open plan stays on screen');
  await page.screenshot({ path: join(artifacts, 'viewer-bad-file.png') });
});
