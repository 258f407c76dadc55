// The plan viewer: reads an instance and a plan (or trace) chosen by the user, replays
// the plan round by round from FORMAT.md's semantics, and draws it. It plans nothing; it
// only shows, so that a bad file never costs the user what is already on screen.

const COLOURS = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#17becf'];
const canvas = document.getElementById('map');
const context = canvas.getContext('2d');
const scrubber = document.getElementById('scrubber');
const playButton = document.getElementById('play');
const message = document.getElementById('message');

let instance = null;
let plan = null;
let timeline = null; // { rounds, positions[r][u], remaining[r][u], doneBy[r] (Set) }
let shown = 0; // the round on screen, fractional while animating
let playing = false;

function readJson(file) {
  return file.text().then((text) => {
    try {
      return JSON.parse(text);
    } catch (error) {
      throw new Error(`${file.name}: not valid JSON (${error.message})`);
    }
  });
}

function checkInstance(doc, name) {
  if (doc.format !== 'c2t-instance/1') throw new Error(`${name}: expected format "c2t-instance/1", found ${JSON.stringify(doc.format)}`);
  if (!Array.isArray(doc.base) || !Array.isArray(doc.tasks) || !Array.isArray(doc.uavs)) throw new Error(`${name}: base, tasks and uavs are required`);
  return { name: doc.name || '', base: doc.base, tasks: doc.tasks, dependencies: doc.dependencies || [], uavs: doc.uavs };
}

function checkPlan(doc, name) {
  if (doc.format === 'c2t-trace/1') doc = doc.plan;
  else if (doc.format !== 'c2t-plan/1') throw new Error(`${name}: expected format "c2t-plan/1" or "c2t-trace/1", found ${JSON.stringify(doc.format)}`);
  if (!doc || !Array.isArray(doc.routes)) throw new Error(`${name}: routes are required`);
  return doc;
}

const position = (node) => (node === 0 ? instance.base : instance.tasks[node - 1].pos);
const distance = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);

// Round r: the task at position r-1 of each route; home after the route ends.
function buildTimeline() {
  const m = instance.tasks.length;
  for (const [u, route] of plan.routes.entries()) {
    for (const task of route) {
      if (!Number.isInteger(task) || task < 1 || task > m) throw new Error(`routes[${u}]: ${task} is not a task of this instance`);
    }
  }
  if (plan.routes.length !== instance.uavs.length) throw new Error(`the plan has ${plan.routes.length} routes, the instance ${instance.uavs.length} UAVs`);
  const rounds = Math.max(0, ...plan.routes.map((r) => r.length)) + 1;
  const positions = [plan.routes.map(() => instance.base)];
  const remaining = [instance.uavs.map((u) => u.range)];
  const doneBy = [new Set()];
  for (let r = 1; r <= rounds; r++) {
    const done = new Set(doneBy[r - 1]);
    positions.push(plan.routes.map((route, u) => {
      const node = r <= route.length ? route[r - 1] : 0;
      if (node !== 0) done.add(node);
      return position(node);
    }));
    remaining.push(plan.routes.map((route, u) => remaining[r - 1][u] - distance(positions[r - 1][u], positions[r][u])));
    doneBy.push(done);
  }
  return { rounds, positions, remaining, doneBy };
}

function summary() {
  const total = instance.tasks.reduce((s, t) => s + t.reward, 0);
  const done = timeline.doneBy[timeline.rounds];
  const reward = [...done].reduce((s, t) => s + instance.tasks[t - 1].reward, 0);
  const rows = plan.routes.map((route, u) => `<li style="color:${COLOURS[u % COLOURS.length]}">UAV ${u}: ${route.length} tasks, distance ${(instance.uavs[u].range - timeline.remaining[timeline.rounds][u]).toFixed(3)} of ${instance.uavs[u].range}</li>`);
  document.getElementById('summary').innerHTML = `<p><strong>ATCR ${(total > 0 ? (100 * reward) / total : 0).toFixed(2)}%</strong>: ${done.size} of ${instance.tasks.length} tasks, ${timeline.rounds} rounds</p><ul>${rows.join('')}</ul>`;
}

function draw() {
  const size = canvas.width;
  const pad = 20;
  const at = (p) => [pad + p[0] * (size - 2 * pad), size - pad - p[1] * (size - 2 * pad)];
  context.clearRect(0, 0, size, size);
  context.strokeStyle = '#ccc';
  context.strokeRect(pad, pad, size - 2 * pad, size - 2 * pad);
  if (!instance) return;
  const round = Math.floor(shown);
  const done = timeline ? timeline.doneBy[round] : new Set();
  const prerequisites = instance.tasks.map(() => []);
  for (const [a, b] of instance.dependencies) prerequisites[b - 1].push(a);
  context.strokeStyle = '#999';
  context.fillStyle = '#999';
  for (const [a, b] of instance.dependencies) arrow(at(position(a)), at(position(b)));
  if (timeline) {
    plan.routes.forEach((route, u) => {
      context.strokeStyle = COLOURS[u % COLOURS.length];
      context.lineWidth = 2;
      context.beginPath();
      const start = at(instance.base);
      context.moveTo(start[0], start[1]);
      for (let r = 1; r <= round; r++) {
        const p = at(timeline.positions[r][u]);
        context.lineTo(p[0], p[1]);
      }
      context.stroke();
      context.lineWidth = 1;
    });
  }
  instance.tasks.forEach((task, k) => {
    const [x, y] = at(task.pos);
    const id = k + 1;
    const unlocked = prerequisites[k].every((p) => done.has(p));
    context.beginPath();
    context.arc(x, y, 5, 0, 2 * Math.PI);
    context.fillStyle = done.has(id) ? '#222' : unlocked ? '#fff' : '#ddd';
    context.strokeStyle = unlocked || done.has(id) ? '#222' : '#aaa';
    context.fill();
    context.stroke();
  });
  const [bx, by] = at(instance.base);
  context.fillStyle = '#000';
  context.fillRect(bx - 8, by - 8, 16, 16);
  if (timeline) drawUavs(at, round);
}

function drawUavs(at, round) {
  const next = Math.min(round + 1, timeline.rounds);
  const t = shown - round;
  plan.routes.forEach((_, u) => {
    const a = timeline.positions[round][u];
    const b = timeline.positions[next][u];
    const [x, y] = at([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
    context.fillStyle = COLOURS[u % COLOURS.length];
    context.beginPath();
    context.moveTo(x, y - 9);
    context.lineTo(x + 7, y + 6);
    context.lineTo(x - 7, y + 6);
    context.closePath();
    context.fill();
    const share = Math.max(0, timeline.remaining[round][u] / instance.uavs[u].range);
    context.fillRect(10, 10 + 12 * u, 120 * share, 8);
    context.strokeStyle = '#333';
    context.strokeRect(10, 10 + 12 * u, 120, 8);
  });
}

function arrow(from, to) {
  const angle = Math.atan2(to[1] - from[1], to[0] - from[0]);
  const end = [to[0] - 7 * Math.cos(angle), to[1] - 7 * Math.sin(angle)];
  context.beginPath();
  context.moveTo(from[0], from[1]);
  context.lineTo(end[0], end[1]);
  context.stroke();
  context.beginPath();
  context.moveTo(end[0], end[1]);
  context.lineTo(end[0] - 6 * Math.cos(angle - 0.4), end[1] - 6 * Math.sin(angle - 0.4));
  context.lineTo(end[0] - 6 * Math.cos(angle + 0.4), end[1] - 6 * Math.sin(angle + 0.4));
  context.closePath();
  context.fill();
}

function show(round) {
  shown = Math.max(0, Math.min(round, timeline ? timeline.rounds : 0));
  scrubber.value = String(Math.floor(shown));
  document.getElementById('round-label').textContent = `Round ${Math.floor(shown)}${timeline ? ` of ${timeline.rounds}` : ''}`;
  draw();
}

function setPlaying(on) {
  playing = on && timeline !== null;
  playButton.textContent = playing ? 'Pause' : 'Play';
  if (playing) requestAnimationFrame(tick);
}

let last = null;
function tick(now) {
  if (!playing) { last = null; return; }
  if (last !== null) {
    const speed = Number(document.getElementById('speed').value);
    show(shown + ((now - last) / 1000) * speed);
    if (shown >= timeline.rounds) { setPlaying(false); return; }
  }
  last = now;
  requestAnimationFrame(tick);
}

async function load(kind, file) {
  try {
    const doc = await readJson(file);
    if (kind === 'instance') {
      const next = checkInstance(doc, file.name);
      const previous = instance;
      instance = next;
      try {
        timeline = plan ? buildTimeline() : null;
      } catch (error) {
        instance = previous;
        throw error;
      }
    } else {
      if (!instance) throw new Error('open the instance first');
      const previous = plan;
      plan = checkPlan(doc, file.name);
      try {
        timeline = buildTimeline();
      } catch (error) {
        plan = previous;
        throw new Error(`${file.name}: ${error.message}`);
      }
    }
    message.textContent = '';
    scrubber.max = String(timeline ? timeline.rounds : 0);
    if (timeline) summary();
    show(0);
  } catch (error) {
    // The files already open stay as they were.
    message.textContent = error.message;
  }
}

document.getElementById('instance-file').addEventListener('change', (e) => e.target.files[0] && load('instance', e.target.files[0]));
document.getElementById('plan-file').addEventListener('change', (e) => e.target.files[0] && load('plan', e.target.files[0]));
playButton.addEventListener('click', () => setPlaying(!playing));
document.getElementById('back').addEventListener('click', () => { setPlaying(false); show(Math.ceil(shown) - 1); });
document.getElementById('forward').addEventListener('click', () => { setPlaying(false); show(Math.floor(shown) + 1); });
scrubber.addEventListener('input', () => { setPlaying(false); show(Number(scrubber.value)); });
document.addEventListener('keydown', (e) => {
  if (e.target instanceof HTMLInputElement && e.target.type !== 'range') return;
  if (e.key === ' ') { e.preventDefault(); setPlaying(!playing); }
  if (e.key === 'ArrowLeft') document.getElementById('back').click();
  if (e.key === 'ArrowRight') document.getElementById('forward').click();
});
draw();
