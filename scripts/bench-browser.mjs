// Greedy inference time of the shipped C2T-JA model in headless Chromium, on the wasm CPU
// backend (and WebGPU where the browser gives an adapter and C2T_BENCH_WEBGPU=1), batch 1:
// the median of several plans per instance after one warm-up, over several instances.
//
//   node scripts/bench-browser.mjs            # needs pkg/ (scripts/build-web.sh) and c2t
//   node scripts/bench-browser.mjs pkg-before pkg   # two builds side by side
//
// Prints a Markdown table, then whether each instance's plan is the native CLI's (`c2t
// solve --solver model` on the same instance, byte for byte). It calls the page's own module (pkg/, or each folder named, under
// the repository root) on the main thread, without the worker, so that only planning is
// timed. With several builds, each runs in a page of its own, in turn, twice over, so that a
// noisy machine slows them alike; each row is one pass.
import { chromium } from 'playwright-core';
import { execFileSync, spawn } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { homedir, tmpdir } from 'node:os';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';

const root = join(dirname(fileURLToPath(import.meta.url)), '..');
const c2t = process.env.C2T_BIN || join(process.env.CARGO_TARGET_DIR || join(homedir(), '.cache', 'c2t', 'target'), 'release', 'c2t');
const sizes = [['T50U3', 50, 3], ['T100U4', 100, 4], ['T200U6', 200, 6]];
// The index's C2T-JA, as models/index.json names it.
const model = JSON.parse(readFileSync(join(root, 'models', 'index.json'), 'utf8')).models.find((m) => m.id === 'c2t-ja').file;
const instances = Number(process.env.C2T_BENCH_INSTANCES || 5);
const repeats = Number(process.env.C2T_BENCH_REPEATS || 5);

const server = spawn(c2t, ['serve', '--port', '0', '--root', root], { stdio: ['ignore', 'pipe', 'inherit'] });
const url = await new Promise((resolve) => server.stdout.once('data', (l) => resolve(l.toString().trim().split(' on ').pop())));
const webgpu = process.env.C2T_BENCH_WEBGPU === '1';
const browser = await chromium.launch({
  executablePath: '/usr/bin/chromium',
  args: ['--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync', ...(webgpu ? ['--enable-unsafe-webgpu'] : ['--disable-gpu'])],
});
const builds = process.argv.length > 2 ? process.argv.slice(2) : ['pkg'];
const passes = builds.length > 1 ? 2 : 1;

// Plans every size with one build's module in a page of its own.
async function measure(build) {
  const page = await browser.newPage();
  await page.goto(url);
  const rows = await page.evaluate(async ({ sizes, instances, repeats, webgpu, build, model }) => {
    const core = await import(`/${build}/c2t_web.js`);
    await core.default();
    const bytes = new Uint8Array(await (await fetch(`/${model}`)).arrayBuffer());
    const planner = await core.Planner.load(bytes, webgpu);
    // Warm-up: the browser compiles a large module with its baseline compiler first and
    // optimizes it in the background; plan until that is done rather than time the first.
    const warm = core.generate('mixed', 200, 6, 1.8, 999);
    for (let k = 0; k < 5; k++) await planner.plan(warm, {});
    const rows = [];
    const plans = [];
    for (const [name, tasks, uavs] of sizes) {
      const medians = [];
      for (let seed = 0; seed < instances; seed++) {
        const instance = core.generate('mixed', tasks, uavs, 1.8, 1000 + seed);
        const first = await planner.plan(instance, {});
        plans.push({ instance: core.instanceJson(instance), plan: core.planJson(first.plan) });
        const times = [];
        for (let r = 0; r < repeats; r++) {
          const started = performance.now();
          await planner.plan(instance, {});
          times.push(performance.now() - started);
        }
        times.sort((a, b) => a - b);
        medians.push(times[Math.floor(times.length / 2)]);
      }
      medians.sort((a, b) => a - b);
      rows.push({ name, backend: planner.backend, median: medians[Math.floor(medians.length / 2)], min: medians[0], max: medians[medians.length - 1] });
    }
    return { rows, plans };
  }, { sizes, instances, repeats, webgpu, build, model });
  await page.close();
  return { rows: rows.rows.map((r) => ({ ...r, build })), plans: rows.plans };
}

// How many of a build's plans are the native CLI's, byte for byte.
function sameAsNative(plans) {
  const folder = mkdtempSync(join(tmpdir(), 'c2t-bench-browser-'));
  let same = 0;
  for (const [i, { instance, plan }] of plans.entries()) {
    const file = join(folder, `instance-${i}.json`);
    writeFileSync(file, instance);
    const native = execFileSync(c2t, ['solve', file, '--solver', 'model', '--model', join(root, model)], { encoding: 'utf8' });
    if (native.trim() === plan.trim()) same++;
  }
  rmSync(folder, { recursive: true, force: true });
  return same;
}

try {
  const rows = [];
  const agree = new Map();
  for (let pass = 0; pass < passes; pass++) {
    for (const build of builds) {
      const measured = await measure(build);
      rows.push(...measured.rows);
      if (!agree.has(build)) agree.set(build, [sameAsNative(measured.plans), measured.plans.length]);
    }
  }
  console.log(`Chromium ${browser.version()}, ${instances} instances (mixed, range 1.8, seeds 1000..), median of ${repeats} plans each after a warm-up`);
  console.log('\n| build | instance | backend | median ms | fastest instance | slowest instance |\n|---|---|---|---:|---:|---:|');
  for (const r of rows) console.log(`| ${r.build} | ${r.name} | ${r.backend} | ${r.median.toFixed(1)} | ${r.min.toFixed(1)} | ${r.max.toFixed(1)} |`);
  console.log('');
  for (const [build, [same, all]] of agree) console.log(`${build}: ${same} of ${all} plans the native CLI's, byte for byte`);
} finally {
  await browser.close();
  server.kill();
}
