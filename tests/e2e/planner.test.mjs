// The planner page driven as a person would, in Debian's headless Chromium: generate,
// plan with the shipped model, play the animation to the end, check the ATCR against the
// CLI's for the same instance and model, draw an instance by hand with a dependency, try
// a cycle, open a bad file, reload and find the work still there, open a shared link,
// and plan on WebGPU (SwiftShader) next to the CPU.
//
// Needs /usr/bin/chromium, the c2t binary (C2T_BIN, or the release build in
// CARGO_TARGET_DIR) and pkg/ (the wasm build). Screenshots go to tests/e2e/artifacts/.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync, spawn } from 'node:child_process';
import { mkdirSync, mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import { tmpdir, homedir } from 'node:os';
import { join, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const root = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
const artifacts = join(root, 'tests', 'e2e', 'artifacts');
const targetDir = process.env.CARGO_TARGET_DIR || join(homedir(), '.cache', 'c2t', 'target');
const c2t = process.env.C2T_BIN || join(targetDir, 'release', 'c2t');
const BASE_FLAGS = ['--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'];

let server, url, scratch;
const browsers = [];

async function launch(extraArgs, env = {}, viewport = { width: 1600, height: 1100 }) {
  const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: [...BASE_FLAGS, ...extraArgs], env: { ...process.env, ...env } });
  browsers.push(browser);
  // A context of its own: a fresh profile, so that no earlier run's storage leaks in.
  const context = await browser.newContext({ viewport });
  const page = await context.newPage();
  const errors = [];
  page.on('pageerror', (error) => errors.push(error));
  page.errors = errors;
  return page;
}

async function open(page, hash = '') {
  await page.goto(url + hash);
  await page.waitForSelector('body[data-ready=true]', { timeout: 60000 });
}

const cli = (args) => execFileSync(c2t, args, { cwd: root, stdio: ['ignore', 'pipe', 'pipe'] }).toString();

before(async () => {
  mkdirSync(artifacts, { recursive: true });
  scratch = mkdtempSync(join(tmpdir(), 'c2t-e2e-'));
  // The page is served by `c2t serve`, as the README's main command serves it.
  server = spawn(c2t, ['serve', '--port', '0', '--root', root], { stdio: ['ignore', 'pipe', 'inherit'] });
  url = await new Promise((resolve, reject) => {
    server.stdout.once('data', (line) => resolve(line.toString().trim().split(' on ').pop()));
    server.once('exit', (code) => reject(new Error(`c2t serve exited with ${code}`)));
  });
});

after(async () => {
  for (const browser of browsers) await browser.close();
  server?.kill();
});

async function generate(page, preset, seed) {
  await page.selectOption('#preset', preset);
  await page.fill('#seed', String(seed));
  await page.click('#generate');
  await page.waitForFunction((name) => document.getElementById('instance-summary').textContent.startsWith(`${name}:`), `${preset}-mixed-${seed}-0`);
}

async function planWith(page, solver, backend = 'cpu') {
  const before = await page.locator('#results tbody tr[data-plan]').count();
  await page.selectOption('#solver', solver);
  if (solver.startsWith('model:')) await page.selectOption('#backend', backend);
  await page.click('#plan');
  await page.waitForFunction((n) => document.querySelectorAll('#results tbody tr[data-plan]').length > n, before, { timeout: 120000 });
  return page.textContent('#result-summary');
}

// A projector, a laptop and a phone: the map comes first. On the two wide screens the whole
// map, the player and the round label are in view without scrolling; on the phone the map
// is the first thing on the page and fits its width.
test('the map and its player are in view first at 1280x720, 1024x768 and 390x844', async () => {
  for (const [width, height] of [[1280, 720], [1024, 768], [390, 844]]) {
    const page = await launch(['--disable-gpu'], {}, { width, height });
    await open(page);
    const box = async (selector) => page.locator(selector).boundingBox();
    const inside = (b) => b && b.x >= 0 && b.y >= 0 && b.x + b.width <= width + 0.5 && b.y + b.height <= height + 0.5;
    const map = await box('#map');
    assert.ok(inside(map), `${width}x${height}: the map lies at ${JSON.stringify(map)}`);
    assert.ok(map.width >= Math.min(width, height) * 0.6, `${width}x${height}: the map is only ${map.width} px wide`);
    if (width > height) {
      for (const selector of ['.player', '#round-label']) {
        const b = await box(selector);
        assert.ok(inside(b), `${width}x${height}: ${selector} lies at ${JSON.stringify(b)}`);
      }
    } else {
      for (const selector of ['#instance-panel', '#plan-panel']) {
        const b = await box(selector);
        assert.ok(b.y >= map.y + map.height, `${width}x${height}: ${selector} comes before the map`);
      }
    }
    await page.screenshot({ path: join(artifacts, `layout-${width}x${height}.png`) });
    assert.deepEqual(page.errors, []);
    await page.context().browser().close();
    browsers.splice(browsers.indexOf(page.context().browser()), 1);
  }
});

// The theme follows the system's preference: dark chrome with light text, and the map on
// its light paper in both themes, as the saved pictures show it.
test('the page follows a dark system theme and keeps the map on light paper', async () => {
  for (const scheme of ['dark', 'light']) {
    const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: [...BASE_FLAGS, '--disable-gpu'] });
    browsers.push(browser);
    const page = await (await browser.newContext({ viewport: { width: 1280, height: 720 }, colorScheme: scheme })).newPage();
    await open(page);
    const colours = await page.evaluate(() => {
      const style = (element) => getComputedStyle(element);
      const luminance = (rgb) => {
        const [r, g, b] = rgb.match(/\d+/g).map(Number);
        return (0.2126 * r + 0.7152 * g + 0.0722 * b) / 255;
      };
      return {
        body: luminance(style(document.body).backgroundColor),
        text: luminance(style(document.body).color),
        map: luminance(style(document.getElementById('map')).backgroundColor),
      };
    });
    if (scheme === 'dark') assert.ok(colours.body < 0.2 && colours.text > 0.8, `dark theme: ${JSON.stringify(colours)}`);
    else assert.ok(colours.body > 0.9 && colours.text < 0.2, `light theme: ${JSON.stringify(colours)}`);
    assert.ok(colours.map > 0.95, `the map's paper is light in the ${scheme} theme: ${JSON.stringify(colours)}`);
  }
});

test('generate, plan with the model, and play to the end: the ATCR is the CLI\'s', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  await generate(page, 'T50U3', 8);
  const summary = await planWith(page, 'model:c2t-ja');

  const instance = join(scratch, 'T50U3-8.json');
  const plan = join(scratch, 'T50U3-8-model.json');
  writeFileSync(instance, cli(['generate', '--preset', 'T50U3', '--seed', '8']));
  // The model the page offers as C2T-JA, from the same index the page reads.
  const model = JSON.parse(readFileSync(join(root, 'models', 'index.json'), 'utf8')).models.find((m) => m.id === 'c2t-ja').file;
  cli(['solve', instance, '--solver', 'model', '--model', model, '--out', plan]);
  const report = JSON.parse(cli(['validate', instance, plan, '--json']));
  assert.ok(summary.includes(`ATCR ${report.metrics.atcr.toFixed(2)}%, ${report.metrics.tasks_done} of 50 tasks, ${report.metrics.rounds} rounds`), `page: ${summary}; CLI: ${JSON.stringify(report.metrics)}`);

  // The attention views follow the plan, computed in the background once it is shown.
  await page.waitForSelector('#layers figure.layer', { timeout: 60000 });
  assert.equal(await page.locator('#layers figure.layer').count(), 3);
  // A CGA channel on the map: a disc behind each task with a message, so the map's SVG
  // picture has more circles than tasks (no rings: the map is at round 0, no history yet
  // beyond the base, so the PHA rings are at the base alone).
  await page.selectOption('#cga-on-map', '1');
  const [cgaDownload] = await Promise.all([page.waitForEvent('download'), page.click('#save-svg')]);
  const cgaPath = join(scratch, 'cga.svg');
  await cgaDownload.saveAs(cgaPath);
  const discs = (readFileSync(cgaPath, 'utf8').match(/<circle [^>]*fill="#6a9c52"/g) || []).length;
  assert.ok(discs > 10, `${discs} tasks with a pred-1 message drawn on the map`);
  await page.selectOption('#cga-on-map', '-1');
  // The shipped C2T-JA has the distance prior, and the panel says what it adds.
  assert.match(await page.textContent('#distance-prior'), /^Distance prior \(beyond the paper\): every \(UAV, task\) pair's logit gets −\(\d+\.\d\d × the leg's length \+ \d+\.\d\d × /);
  // The narration gives the model's probability of each move.
  assert.match(await page.textContent('#narration'), /^Round 1: UAV \d+ takes task \d+ \(p \d\.\d\d\)/);

  // PHA as one compact heatmap, and on the map as rings around the UAVs' visited nodes:
  // the map's SVG picture has a circle per task, and the rings besides while they are shown.
  for (let k = 0; k < 3; k++) await page.click('#forward');
  assert.equal(await page.locator('#round-view canvas.pha-heatmap').count(), 1);
  // Pointing at the decision heatmap: an open pair's probability, a masked pair's reason.
  await page.locator('#round-view canvas.heatmap').scrollIntoViewIfNeeded();
  const heat = await page.locator('#round-view canvas.heatmap').boundingBox();
  const columns = 51;
  const said = [];
  for (let j = 0; j < columns; j++) {
    await page.mouse.move(heat.x + ((j + 0.5) / columns) * heat.width, heat.y + heat.height / 6);
    said.push(await page.textContent('#heatmap-why'));
  }
  assert.ok(said.some((t) => /^UAV 0 → (task \d+|the base): p = \d\.\d{3} before this pick\.$/.test(t)), said.join('\n'));
  assert.ok(said.some((t) => /^UAV 0 → task \d+: masked, (UAV \d+ did it in round \d|it needs tasks? [\d, and]+ done first|UAV 0 would need|UAV \d+ takes task)/.test(t)), said.join('\n'));
  const circles = async () => {
    const [download] = await Promise.all([page.waitForEvent('download'), page.click('#save-svg')]);
    const file = join(scratch, 'pha.svg');
    await download.saveAs(file);
    return (readFileSync(file, 'utf8').match(/<circle /g) || []).length;
  };
  assert.ok((await circles()) > 50, 'history attention rings on the map');
  await page.uncheck('#pha-on-map');
  assert.equal(await circles(), 50, 'without history attention, a circle per task');
  await page.check('#pha-on-map');
  await page.click('#start');
  assert.equal(await page.locator('#round-view canvas.heatmap').count(), 1);

  await page.selectOption('#speed', '8');
  await page.click('#play');
  const rounds = report.metrics.rounds;
  await page.waitForFunction((r) => document.getElementById('round-label').textContent === `Round ${r} of ${r}`, rounds, { timeout: 60000, polling: 200 }).catch(async (error) => {
    const state = await page.evaluate(() => [document.getElementById('round-label').textContent, document.getElementById('play').textContent, document.visibilityState]);
    throw new Error(`the animation did not reach round ${rounds}: ${JSON.stringify(state)} (${error.message})`);
  });
  assert.equal(await page.locator('#range-bars .range-bar').count(), 3);
  await page.screenshot({ path: join(artifacts, 'planner-model-end.png') });
  await page.keyboard.press('ArrowLeft');
  assert.equal(await page.textContent('#round-label'), `Round ${rounds - 1} of ${rounds}`);

  // Select a task (outside edit mode): its channels and heads are shown.
  const box = await page.locator('#map').boundingBox();
  const task = JSON.parse(cli(['generate', '--preset', 'T50U3', '--seed', '8'])).tasks[0].pos;
  const at = (p) => [box.x + (24 + p[0] * 712) * (box.width / 760), box.y + (736 - p[1] * 712) * (box.height / 760)];
  await page.mouse.click(...at(task));
  await page.waitForFunction(() => document.getElementById('node-view').textContent.includes('task 1'));
  await page.screenshot({ path: join(artifacts, 'planner-attention.png') });

  // Best of 4 samples over the 8 symmetries keeps the greedy plan unless it finds better.
  await page.selectOption('#decoding', 'sample');
  await page.fill('#samples', '4');
  await page.check('#symmetries');
  const best = await planWith(page, 'model:c2t-ja');
  const atcr = (text) => Number(text.match(/ATCR ([0-9.]+)%/)[1]);
  assert.ok(atcr(best) >= report.metrics.atcr, `best of N: ${best}`);
  assert.match(best, /^C2T-JA, best of 4, ×8 symmetries: /);
  // At a temperature below 1 the page's plan is the CLI's with the same options.
  await page.fill('#temperature', '0.3');
  const cooled = await planWith(page, 'model:c2t-ja');
  const cooledPlan = join(scratch, 'T50U3-8-cooled.json');
  cli(['solve', instance, '--solver', 'model', '--model', model, '--samples', '4', '--symmetries', '--temperature', '0.3', '--out', cooledPlan]);
  const cooledReport = JSON.parse(cli(['validate', instance, cooledPlan, '--json']));
  assert.match(cooled, /^C2T-JA, best of 4 at temperature 0.3, ×8 symmetries: /);
  assert.ok(cooled.includes(`ATCR ${cooledReport.metrics.atcr.toFixed(2)}%, ${cooledReport.metrics.tasks_done} of 50 tasks`), `page: ${cooled}; CLI: ${JSON.stringify(cooledReport.metrics)}`);
  await page.fill('#temperature', '0');
  await page.click('#plan');
  await page.waitForFunction(() => /temperature must be a positive number/.test(document.getElementById('status').textContent));
  await page.fill('#temperature', '1');
  await page.uncheck('#symmetries');

  // Beam search with greedy rollouts: the page's plan is the CLI's, and no worse than greedy.
  await page.selectOption('#decoding', 'beam');
  await page.fill('#beam-width', '2');
  await page.fill('#beam-expansion', '3');
  const beamed = await planWith(page, 'model:c2t-ja');
  const beamPlan = join(scratch, 'T50U3-8-beam.json');
  cli(['solve', instance, '--solver', 'model', '--model', model, '--beam', '2x3', '--out', beamPlan]);
  const beamReport = JSON.parse(cli(['validate', instance, beamPlan, '--json']));
  assert.match(beamed, /^C2T-JA, beam 2 × 3: /);
  assert.ok(beamed.includes(`ATCR ${beamReport.metrics.atcr.toFixed(2)}%, ${beamReport.metrics.tasks_done} of 50 tasks`), `page: ${beamed}; CLI: ${JSON.stringify(beamReport.metrics)}`);
  assert.ok(beamReport.metrics.atcr >= report.metrics.atcr, `beam ${beamReport.metrics.atcr} below greedy ${report.metrics.atcr}`);
  await page.fill('#beam-width', '0');
  await page.click('#plan');
  await page.waitForFunction(() => /width and expansion must be whole numbers/.test(document.getElementById('status').textContent));
  await page.fill('#beam-width', '2');
  await page.selectOption('#decoding', 'greedy');

  // The search from the model's plan keeps it unless it finds better, and the round view
  // says where the kept plan came from.
  await page.fill('#then-search', '0.3');
  const searched = await planWith(page, 'model:c2t-ja');
  assert.match(searched, /^C2T-JA, then the search 0.3 s: /);
  assert.ok(atcr(searched) >= report.metrics.atcr, `search from the model: ${searched}`);
  await page.waitForFunction(() => /came from the search, started from the model's plan \(ATCR \d+\.\d\d%\)/.test(document.getElementById('round-view').textContent));
  await page.fill('#then-search', '-1');
  await page.click('#plan');
  await page.waitForFunction(() => /search after the model takes a time of 0 seconds or more/.test(document.getElementById('status').textContent));
  await page.fill('#then-search', '0');

  // A greedy plan, compared with the model's first plan.
  await planWith(page, 'greedy');
  await page.check('#results input[name=compare][value="0"]');
  await page.waitForFunction(() => /^Greedy: .* Compared with C2T-JA: [+-]\d+\.\d\d points ATCR/.test(document.getElementById('result-summary').textContent));
  await page.screenshot({ path: join(artifacts, 'planner-compare.png') });

  // Above the inspection's size limit the model still plans, and the attention panel says
  // why it has nothing to show.
  await page.selectOption('#preset', '');
  await page.fill('#tasks', '400');
  await page.fill('#uavs', '8');
  await page.click('#generate');
  await page.waitForFunction(() => /: 400 tasks/.test(document.getElementById('instance-summary').textContent));
  assert.match(await planWith(page, 'model:c2t-ja'), /^C2T-JA: ATCR \d+\.\d\d%/);
  assert.match(await page.textContent('#attention'), /computed for instances of up to 300 tasks: .* this instance has 400\. The plan itself has no such limit\./);
  assert.deepEqual(page.errors, []);
});

test('draw by hand, refuse a cycle, open a bad file, and find the work after a reload', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  await page.click('#new-drawing');
  assert.ok(await page.isChecked('#edit-mode'));
  const box = await page.locator('#map').boundingBox();
  const at = (x, y) => [box.x + (24 + x * 712) * (box.width / 760), box.y + (736 - y * 712) * (box.height / 760)];
  for (const [x, y] of [[0.3, 0.7], [0.7, 0.7], [0.5, 0.2]]) await page.mouse.click(...at(x, y));
  await page.waitForFunction(() => document.getElementById('instance-summary').textContent.includes('3 tasks, 0 dependencies'));

  // Shift-drag from task 1 to task 2: task 2 needs task 1.
  const link = async (a, b) => {
    await page.keyboard.down('Shift');
    await page.mouse.move(...at(...a));
    await page.mouse.down();
    await page.mouse.move(...at(...b), { steps: 5 });
    await page.mouse.up();
    await page.keyboard.up('Shift');
  };
  await link([0.3, 0.7], [0.7, 0.7]);
  await page.waitForFunction(() => document.getElementById('instance-summary').textContent.includes('3 tasks, 1 dependencies'));
  // And back again would close a cycle: refused, with the tasks named.
  await link([0.7, 0.7], [0.3, 0.7]);
  await page.waitForFunction(() => /cycle/i.test(document.getElementById('status').textContent));
  assert.match(await page.textContent('#instance-summary'), /3 tasks, 1 dependencies/);
  await page.screenshot({ path: join(artifacts, 'planner-cycle-refused.png') });

  // Drag task 3 somewhere else, undo it, redo it.
  await page.mouse.move(...at(0.5, 0.2));
  await page.mouse.down();
  await page.mouse.move(...at(0.55, 0.3), { steps: 5 });
  await page.mouse.up();
  await page.waitForFunction(() => /Moved task 3/.test(document.getElementById('status').textContent));
  await page.keyboard.press('Control+z');
  await page.waitForFunction(() => /Undone/.test(document.getElementById('status').textContent));
  await page.keyboard.press('Control+Shift+z');
  await page.waitForFunction(() => /Redone/.test(document.getElementById('status').textContent));

  const summary = await planWith(page, 'greedy');
  assert.match(summary, /ATCR 100\.00%, 3 of 3 tasks/);

  // Why: out of edit mode, pointing at a task says what holds it at the round shown.
  await page.uncheck('#edit-mode');
  await page.keyboard.press('Home');
  await page.mouse.move(...at(0.7, 0.7));
  await page.waitForFunction(() => /^Task 2 cannot be taken in round 1: it needs task 1 done first\.$/.test(document.getElementById('why').textContent));
  await page.keyboard.press('End');
  // End moves the player to the last round and leaves the page where it is.
  await page.waitForFunction(() => /^Round (\d+) of \1$/.test(document.getElementById('round-label').textContent));
  assert.deepEqual(await page.locator('#map').boundingBox(), box);
  await page.mouse.move(...at(0.705, 0.7));
  await page.waitForFunction(() => /^Task 2 was done by UAV \d in round \d\.$/.test(document.getElementById('why').textContent));
  // Off the tasks, with nothing selected (a click on an empty spot clears the selection).
  await page.mouse.click(box.x + 2, box.y + 2);
  await page.waitForFunction(() => /^Point at a task/.test(document.getElementById('why').textContent));
  await page.check('#edit-mode');

  // A bad file: a clear message, and the drawing stays.
  const bad = join(scratch, 'bad.json');
  writeFileSync(bad, '{"format": "c2t-instance/1", "base": ');
  await page.setInputFiles('#instance-file', bad);
  await page.waitForFunction(() => /bad\.json: .*line 1/.test(document.getElementById('status').textContent));
  assert.match(await page.textContent('#instance-summary'), /3 tasks, 1 dependencies/);
  await page.screenshot({ path: join(artifacts, 'planner-bad-file.png') });

  await page.reload();
  await page.waitForSelector('body[data-ready=true]');
  assert.match(await page.textContent('#instance-summary'), /drawn: 3 tasks, 1 dependencies, 2 UAVs/);
  assert.match(await page.textContent('#result-summary'), /ATCR 100\.00%/);

  // A shared link replaces the work, which stays one undo away.
  await open(page, '#preset=T20U2&seed=3');
  assert.match(await page.textContent('#instance-summary'), /^T20U2-mixed-3-0: 20 tasks/);
  await page.keyboard.press('Control+z');
  await page.waitForFunction(() => /drawn: 3 tasks/.test(document.getElementById('instance-summary').textContent));
  assert.deepEqual(page.errors, []);
});

// Every kind of edit changes the instance as it says, and undo and redo each bring back
// exactly the instance before and after it: add, move, dependency added and removed,
// reward, UAV count, a UAV's range, and delete with the tasks after it renumbered.
test('every kind of edit changes the instance, and undo and redo each restore it exactly', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  await page.click('#new-drawing');
  const box = await page.locator('#map').boundingBox();
  const at = (x, y) => [box.x + (24 + x * 712) * (box.width / 760), box.y + (736 - y * 712) * (box.height / 760)];
  // The instance as the page keeps it (what a reload or Save instance would give).
  const current = () => page.evaluate(() => JSON.parse(localStorage.getItem('c2t.work.v1')).instance);
  const status = async (pattern) => page.waitForFunction((source) => new RegExp(source).test(document.getElementById('status').textContent), pattern.source);
  const near = (actual, expected, what) => assert.ok(Math.abs(actual[0] - expected[0]) < 0.01 && Math.abs(actual[1] - expected[1]) < 0.01, `${what}: ${actual} against ${expected}`);
  // Runs an edit, checks the result, then undoes it (the instance before, exactly) and redoes it (the instance after, exactly).
  const step = async (name, edit, check) => {
    const before = await current();
    await edit();
    const after = await current();
    assert.notDeepEqual(after, before, `${name}: the instance changed`);
    check(after, before);
    await page.click('#undo');
    await status(/Undone/);
    assert.deepEqual(await current(), before, `${name}: undo restores the instance before it`);
    await page.click('#redo');
    await status(/Redone/);
    assert.deepEqual(await current(), after, `${name}: redo restores the instance after it`);
  };
  const drag = async (from, to, shift = false) => {
    if (shift) await page.keyboard.down('Shift');
    await page.mouse.move(...at(...from));
    await page.mouse.down();
    await page.mouse.move(...at(...to), { steps: 5 });
    await page.mouse.up();
    if (shift) await page.keyboard.up('Shift');
  };
  const select = async (x, y) => {
    await page.mouse.click(...at(x, y));
    await page.waitForSelector('#reward-label:not([hidden])');
  };
  const field = async (selector, value) => {
    // As a person leaves a field: the browser's own change event, once.
    await page.fill(selector, String(value));
    await page.locator(selector).blur();
  };

  const spots = [[0.2, 0.8], [0.8, 0.8], [0.5, 0.3]];
  for (const [k, spot] of spots.entries()) {
    await step(`add task ${k + 1}`, async () => {
      await page.mouse.click(...at(...spot));
      await status(new RegExp(`Added task ${k + 1}\\.`));
    }, (after, before) => {
      assert.equal(after.tasks.length, before.tasks.length + 1);
      near(after.tasks[k].pos, spot, `task ${k + 1}`);
      assert.equal(after.tasks[k].reward, 1);
      assert.deepEqual(after.tasks.slice(0, k), before.tasks);
    });
  }
  await step('move task 3', async () => {
    await drag([0.5, 0.3], [0.6, 0.4]);
    await status(/Moved task 3/);
  }, (after, before) => {
    near(after.tasks[2].pos, [0.6, 0.4], 'task 3');
    assert.deepEqual(after.tasks.slice(0, 2), before.tasks.slice(0, 2));
  });
  await step('move the base', async () => {
    await drag([0.5, 0.5], [0.45, 0.1]);
    await status(/Moved the base/);
  }, (after, before) => {
    near(after.base, [0.45, 0.1], 'the base');
    assert.deepEqual(after.tasks, before.tasks);
  });
  await step('add dependency 1 -> 2', async () => {
    await drag([0.2, 0.8], [0.8, 0.8], true);
    await status(/Task 2 now needs task 1 first/);
  }, (after) => assert.deepEqual(after.dependencies, [[1, 2]]));
  await step('add dependency 2 -> 3', async () => {
    await drag([0.8, 0.8], [0.6, 0.4], true);
    await status(/Task 3 now needs task 2 first/);
  }, (after) => assert.deepEqual(after.dependencies, [[1, 2], [2, 3]]));
  await step('remove dependency 1 -> 2', async () => {
    await drag([0.2, 0.8], [0.8, 0.8], true);
    await status(/Removed the dependency 1 → 2/);
  }, (after) => assert.deepEqual(after.dependencies, [[2, 3]]));
  await step('reward of task 2', async () => {
    await select(0.8, 0.8);
    await field('#reward', 2.5);
    await status(/Task 2 now has reward 2\.5/);
  }, (after, before) => {
    assert.equal(after.tasks[1].reward, 2.5);
    assert.deepEqual({ ...after, tasks: [] }, { ...before, tasks: [] });
  });
  await step('UAV count', async () => {
    await field('#uav-count', 3);
    await status(/The team now has 3 UAVs/);
  }, (after, before) => assert.deepEqual(after.uavs, [...before.uavs, before.uavs.at(-1)]));
  await step('range of UAV 1', async () => {
    await field('#uav-ranges input[data-uav="1"]', 1.25);
    await status(/UAV 1 now has range 1\.25/);
  }, (after, before) => assert.deepEqual(after.uavs.map((u) => u.range), [before.uavs[0].range, 1.25, before.uavs[2].range]));
  await step('delete task 1', async () => {
    await select(0.2, 0.8);
    await page.click('#delete-task');
    await status(/Deleted task 1\./);
  }, (after, before) => {
    // Tasks 2 and 3 become 1 and 2, and so does the dependency between them.
    assert.deepEqual(after.tasks, before.tasks.slice(1));
    assert.deepEqual(after.dependencies, [[1, 2]]);
  });
  assert.match(await page.textContent('#instance-summary'), /drawn: 2 tasks, 1 dependencies, 3 UAVs/);
  assert.deepEqual(page.errors, []);
});

// Share carries the work itself: a drawn instance and its plan at a round reach a fresh
// browser through the link; a damaged link says so and changes nothing.
test('Share gives a link that opens the drawn instance and its plan at the round shown', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  await page.click('#new-drawing');
  const box = await page.locator('#map').boundingBox();
  const at = (x, y) => [box.x + (24 + x * 712) * (box.width / 760), box.y + (736 - y * 712) * (box.height / 760)];
  for (const [x, y] of [[0.3, 0.7], [0.7, 0.7], [0.5, 0.2], [0.2, 0.3]]) await page.mouse.click(...at(x, y));
  await page.waitForFunction(() => document.getElementById('instance-summary').textContent.includes('4 tasks'));
  await page.click('#edit-mode');
  await planWith(page, 'greedy');
  await page.click('#forward');
  await page.waitForFunction(() => /^Round 1 of/.test(document.getElementById('round-label').textContent));
  const summary = await page.textContent('#instance-summary');
  const rounds = (await page.textContent('#round-label')).replace('Round 1 ', '');
  await page.click('#share');
  await page.waitForFunction(() => !document.getElementById('share-url').hidden);
  const link = await page.inputValue('#share-url');
  assert.match(link, /#w=[A-Za-z0-9_-]+$/);

  const other = await launch(['--disable-gpu']);
  await other.goto(link);
  await other.waitForSelector('body[data-ready=true]', { timeout: 60000 });
  assert.equal(await other.textContent('#instance-summary'), summary);
  assert.equal(await other.textContent('#round-label'), `Round 1 ${rounds}`);
  assert.match(await other.textContent('#results tbody'), /Shared: /);
  assert.match(await other.textContent('#status'), /Opened the shared .* with its plan at round 1/);
  await other.screenshot({ path: join(artifacts, 'planner-shared-link.png') });

  await other.goto(link.replace(/#w=.*/, '#w=AAAAbroken'));
  await other.waitForFunction(() => /The link is damaged/.test(document.getElementById('status').textContent));
  assert.equal(await other.textContent('#instance-summary'), summary, 'a damaged link changes nothing');
  assert.deepEqual(page.errors, []);
  assert.deepEqual(other.errors, []);
});

// The other solvers and the files: AM-joint's saved plan is the CLI's route for route, the
// saved instance is the CLI's file, the search plans within its limit, a saved plan opens
// again as a plan, and a cancelled plan adds nothing.
test('AM-joint and the search plan, files save as the CLI writes them and open again, and Cancel stops a plan', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  await generate(page, 'T20U2', 3);
  const instance = join(scratch, 'T20U2-3.json');
  writeFileSync(instance, cli(['generate', '--preset', 'T20U2', '--seed', '3']));

  await planWith(page, 'model:am-joint');
  const saved = join(scratch, 'am-joint-plan.json');
  const [planDownload] = await Promise.all([page.waitForEvent('download'), page.click('#export-plan')]);
  await planDownload.saveAs(saved);
  const model = JSON.parse(readFileSync(join(root, 'models', 'index.json'), 'utf8')).models.find((m) => m.id === 'am-joint').file;
  const cliPlan = JSON.parse(cli(['solve', instance, '--solver', 'model', '--model', model]));
  assert.deepEqual(JSON.parse(readFileSync(saved, 'utf8')).routes, cliPlan.routes, 'the page\'s AM-joint plan is the CLI\'s');

  const savedInstance = join(scratch, 'saved-instance.json');
  const [instanceDownload] = await Promise.all([page.waitForEvent('download'), page.click('#export-instance')]);
  await instanceDownload.saveAs(savedInstance);
  assert.equal(readFileSync(savedInstance, 'utf8').trimEnd(), readFileSync(instance, 'utf8').trimEnd());

  await page.selectOption('#solver', 'search');
  await page.fill('#time-limit', '0.3');
  const summary = await planWith(page, 'search');
  assert.match(summary, /^Search, 0\.3 s: ATCR \d+\.\d\d%/);

  const rows = async () => page.locator('#results tbody tr[data-plan]').count();
  const before = await rows();
  await page.setInputFiles('#plan-file', saved);
  await page.waitForFunction((n) => document.querySelectorAll('#results tbody tr[data-plan]').length > n, before);
  assert.match(await page.textContent('#results tbody'), /File am-joint-plan\.json/);

  await page.fill('#time-limit', '60');
  const count = await rows();
  await page.click('#plan');
  await page.waitForSelector('#cancel:not([hidden])');
  await page.click('#cancel');
  await page.waitForFunction(() => !document.getElementById('plan').disabled, null, { timeout: 20000 });
  assert.match(await page.textContent('#status'), /cancel/i);
  assert.equal(await rows(), count, 'a cancelled plan adds no row');
  assert.deepEqual(page.errors, []);
});

// Pictures for slides: the map at the round on screen with its caption, as SVG (the same
// drawing as the canvas: a circle per task, the caption's ATCR at that round) and as PNG
// (the map's width, the caption below it).
test('the map at a round saves as an SVG and a PNG picture with its caption, and the plan as a WebM video', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  await generate(page, 'T20U2', 5);
  const instance = join(scratch, 'T20U2-5.json');
  writeFileSync(instance, cli(['generate', '--preset', 'T20U2', '--seed', '5']));
  const plan = join(scratch, 'T20U2-5-greedy.json');
  writeFileSync(plan, cli(['solve', instance, '--solver', 'greedy']));
  const atcr = /ATCR (\d+\.\d\d)%/.exec(cli(['validate', instance, plan]))[1];
  await planWith(page, 'greedy');
  await page.click('#start');
  for (let k = 0; k < 3; k++) await page.click('#forward');
  await page.waitForFunction(() => document.getElementById('round-label').textContent.startsWith('Round 3 '));
  // The narration tells the round about to be played, the CLI trace's round 4.
  const trace = JSON.parse(cli(['solve', instance, '--solver', 'greedy', '--trace']));
  const moves = trace.rounds[3].assignments.map(([uav, node]) => (node === 0 ? `UAV ${uav} heads home` : `UAV ${uav} takes task ${node}`));
  const told = await page.textContent('#narration');
  assert.ok(told.startsWith(`Round 4: ${moves.join(' and ')}`), `narration: ${told}; trace: ${moves}`);

  const [svgDownload] = await Promise.all([page.waitForEvent('download'), page.click('#save-svg')]);
  assert.match(svgDownload.suggestedFilename(), /^T20U2-mixed-5-0-round-3\.svg$/);
  const svgPath = join(scratch, 'picture.svg');
  await svgDownload.saveAs(svgPath);
  const svg = readFileSync(svgPath, 'utf8');
  assert.match(svg, /^<\?xml[^>]*>\s*<svg xmlns="http:\/\/www\.w3\.org\/2000\/svg" width="760" height="864"/);
  // One circle per task (no task is selected, so no selection ring).
  assert.equal((svg.match(/<circle /g) || []).length, 20, 'a circle per task');
  assert.match(svg, /Greedy[^<]*, round 3 of \d+: \d+ tasks done, ATCR \d+\.\d\d%/);
  assert.ok(svg.includes(`ATCR ${atcr}%)`), `the caption's whole-plan ATCR is the CLI's ${atcr}%`);
  for (const u of [0, 1]) assert.ok(svg.includes(`>UAV ${u}</text>`), `the legend names UAV ${u}`);

  const [pngDownload] = await Promise.all([page.waitForEvent('download'), page.click('#save-png')]);
  const pngPath = join(scratch, 'picture.png');
  await pngDownload.saveAs(pngPath);
  const png = readFileSync(pngPath);
  assert.deepEqual([...png.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a], 'a PNG file');
  assert.deepEqual([png.readUInt32BE(16), png.readUInt32BE(20)], [760, 864], 'the map\'s width, the caption below');

  // The whole plan as a video, recorded in real time (a few seconds for these rounds).
  const [webmDownload] = await Promise.all([page.waitForEvent('download', { timeout: 60000 }), page.click('#save-webm')]);
  assert.match(webmDownload.suggestedFilename(), /^T20U2-mixed-5-0-plan\.webm$/);
  const webmPath = join(scratch, 'plan.webm');
  await webmDownload.saveAs(webmPath);
  const webm = readFileSync(webmPath);
  assert.deepEqual([...webm.subarray(0, 4)], [0x1a, 0x45, 0xdf, 0xa3], 'a WebM (EBML) file');
  assert.ok(webm.length > 10000, `the video has frames (${webm.length} bytes)`);
  assert.match(await page.textContent('#status'), /The animation is saved/);

  // Stepping through: Play runs one round and stops, and the map draws the next round's
  // moves as dashed arrows, one per UAV on the move (a path and its head each).
  await page.check('#step-through');
  await page.click('#start');
  await page.click('#play');
  await page.waitForFunction(() => document.getElementById('play').textContent === 'Play', null, { timeout: 20000 });
  assert.equal(await page.textContent('#round-label'), `Round 1 of ${trace.rounds.length}`);
  const [storyDownload] = await Promise.all([page.waitForEvent('download'), page.click('#save-svg')]);
  const storyPath = join(scratch, 'story.svg');
  await storyDownload.saveAs(storyPath);
  const dashed = (readFileSync(storyPath, 'utf8').match(/<path [^>]*stroke-dasharray="5 4"/g) || []).length;
  assert.ok(dashed >= trace.rounds[1].assignments.length, `${dashed} dashed arrows for round 2's ${trace.rounds[1].assignments.length} moves`);
  assert.deepEqual(page.errors, []);
});

test('the model plans on WebGPU, and the plan is the CPU\'s', async () => {
  const page = await launch(
    ['--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-vulkan=swiftshader', '--use-angle=vulkan'],
    { VK_ICD_FILENAMES: '/usr/lib/chromium/vk_swiftshader_icd.json' },
  );
  // A tiny instance: WebGPU on SwiftShader is about a hundred times slower than the CPU.
  await open(page, '#structure=mixed&tasks=8&uavs=2&range=1.2&seed=3');
  const gpu = await planWith(page, 'model:c2t-ja', 'auto');
  assert.equal(await page.getAttribute('#backend-label', 'data-backend'), 'webgpu', await page.textContent('#backend-label'));
  const cpu = await planWith(page, 'model:c2t-ja', 'cpu');
  assert.equal(await page.getAttribute('#backend-label', 'data-backend'), 'cpu');
  assert.equal(gpu.replace(/^.*?:/, ''), cpu.replace(/^.*?:/, ''));
  // The plans themselves, as the page saves them: the same routes.
  const saved = async (index) => {
    await page.check(`#results input[name=show][value="${index}"]`);
    const [download] = await Promise.all([page.waitForEvent('download'), page.click('#export-plan')]);
    const path = join(scratch, `webgpu-test-${index}.json`);
    await download.saveAs(path);
    return JSON.parse(readFileSync(path, 'utf8')).routes;
  };
  assert.deepEqual(await saved(0), await saved(1));
  // The beam search reads the logits back once per round of the beam, asynchronously on
  // WebGPU: the same plan on both backends.
  await page.selectOption('#decoding', 'beam');
  await page.fill('#beam-width', '2');
  await page.fill('#beam-expansion', '2');
  const gpuBeam = await planWith(page, 'model:c2t-ja', 'auto');
  assert.equal(await page.getAttribute('#backend-label', 'data-backend'), 'webgpu');
  const cpuBeam = await planWith(page, 'model:c2t-ja', 'cpu');
  assert.match(gpuBeam, /^C2T-JA, beam 2 × 2: /);
  assert.equal(gpuBeam.replace(/^.*?:/, ''), cpuBeam.replace(/^.*?:/, ''));
  assert.deepEqual(await saved(2), await saved(3));
  await page.screenshot({ path: join(artifacts, 'planner-webgpu.png') });
  assert.deepEqual(page.errors, []);
});

test('once served, the page works offline', async () => {
  const page = await launch(['--disable-gpu']);
  await open(page);
  // The first visit installs the service worker; the second is under its control, and
  // fills its cache with everything the page and the worker load.
  await page.evaluate(() => navigator.serviceWorker.ready);
  await page.reload();
  await page.waitForSelector('body[data-ready=true]');
  await planWith(page, 'model:c2t-ja');
  await page.context().setOffline(true);
  await page.reload();
  await page.waitForSelector('body[data-ready=true]', { timeout: 60000 });
  await generate(page, 'T20U2', 5);
  assert.match(await planWith(page, 'greedy'), /^Greedy: ATCR/);
  assert.match(await planWith(page, 'model:c2t-ja'), /^C2T-JA: ATCR/);
  await page.context().setOffline(false);
  assert.deepEqual(page.errors, []);
});
