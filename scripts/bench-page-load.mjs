// The page's load, measured as a person opens it from a warm local server: the bytes
// transferred until the page is interactive (its `data-ready` flag: the core's wasm is
// instantiated, the presets are read and a first instance is on the map) and the time from
// navigation to then, the median of REPEAT fresh browser contexts (an empty cache each).
// Each ROOT is a folder served by `c2t serve` (a checkout with its pkg/), so that two builds
// are measured side by side in one run:
//   node scripts/bench-page-load.mjs ROOT [ROOT...]      (REPEAT=N, default 7)
import { spawn } from 'node:child_process';
import { homedir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

const roots = process.argv.slice(2);
if (roots.length === 0) {
  console.error('usage: node scripts/bench-page-load.mjs ROOT [ROOT...]');
  process.exit(2);
}
const repeat = Number(process.env.REPEAT ?? 7);
const c2t = process.env.C2T_BIN || join(process.env.CARGO_TARGET_DIR || join(homedir(), '.cache', 'c2t', 'target'), 'release', 'c2t');

async function serve(root) {
  const server = spawn(c2t, ['serve', '--port', '0', '--root', root], { stdio: ['ignore', 'pipe', 'inherit'] });
  const url = await new Promise((resolve, reject) => {
    server.stdout.once('data', (line) => resolve(line.toString().trim().split(' on ').pop()));
    server.once('exit', (code) => reject(new Error(`c2t serve exited with ${code}`)));
  });
  return { server, url };
}

const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--no-sandbox', '--disable-gpu'] });
const results = [];
for (const root of roots) {
  const { server, url } = await serve(root);
  const bytes = [];
  const times = [];
  for (let k = 0; k < repeat; k++) {
    const context = await browser.newContext({ viewport: { width: 1280, height: 720 } });
    const page = await context.newPage();
    const cdp = await context.newCDPSession(page);
    await cdp.send('Network.enable');
    let transferred = 0;
    cdp.on('Network.loadingFinished', (event) => {
      transferred += event.encodedDataLength;
    });
    await page.goto(url);
    await page.waitForSelector('body[data-ready=true]', { timeout: 60000 });
    const ready = await page.evaluate(() => performance.now());
    bytes.push(transferred);
    times.push(ready);
    await context.close();
  }
  server.kill();
  results.push({ root, megabytes: median(bytes) / 1e6, ms: median(times) });
}
await browser.close();
console.log('| build | transferred before interactive (MB) | time to interactive (ms, median of ' + repeat + ') |');
console.log('|---|---|---|');
for (const r of results) console.log(`| ${r.root} | ${r.megabytes.toFixed(2)} | ${r.ms.toFixed(0)} |`);
