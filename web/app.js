// The planner page: the user's work (an instance and its plans), editing with undo,
// files, persistence across reloads, the planning worker, the animation and the
// attention views. The core (pkg/, built from web/src/lib.rs) does everything that is
// about instances and plans: generating, checking, reading and writing files; the
// worker (worker.js) runs the solvers.
import init, * as core from '../pkg/core/c2t_web.js';
import { MapView } from './map.js';
import { animationWebm, picturePng, pictureSvg } from './picture.js';
import { timeline, remainingAt, colour } from './timeline.js';
import * as edit from './editor.js';
import { renderLayers, renderNode, renderRound } from './attention.js';
import { narration, pairText, roundStory, whyText } from './explain.js';
import { LINK_LIMIT, deflated, inflated } from './links.js';
import { PlanningWorker } from './planning.js';
import { restoreWork, saveWork } from './storage.js';

const $ = (id) => document.getElementById(id);
const DEFAULT_SETUP = { preset: 'T50U3', structure: 'mixed', tasks: 50, uavs: 3, range: 1.8, seed: 1 };

// The user's work. Plans belong to the instance they were made for; an edit starts a new
// state whose plans are empty, and undo brings the old instance back with its plans.
let work = { instance: null, plans: [], shown: -1, compare: -1 };
const history = new edit.History();
// What is on screen, not part of the work.
const screen = { t: 0, playing: false, selected: null, hover: null, labels: false, pick: 0, layer: -1, drag: null, preview: null, phaOnMap: true, stepThrough: false, cgaChannel: -1 };
let mapView;
let models = [];
let presets = [];
let planning = null; // the request in flight, if any
const lines = new WeakMap(); // plan result -> timeline

// ---------------------------------------------------------------- messages

function say(text, kind = 'info') {
  const status = $('status');
  status.textContent = text;
  status.className = kind;
}

function errorText(error) {
  return error?.message ?? String(error);
}

// ---------------------------------------------------------------- work and history

function lineOf(entry) {
  if (!entry) return null;
  if (!lines.has(entry.result)) lines.set(entry.result, timeline(work.instance, entry.result.trace));
  return lines.get(entry.result);
}

// Replaces the work, recording the old one for undo.
function commit(next) {
  history.record(work);
  work = next;
  afterChange();
}

function afterChange({ keepTime = false } = {}) {
  if (!keepTime) {
    screen.t = 0;
    screen.playing = false;
  }
  if (screen.selected != null && (!work.instance || screen.selected > work.instance.tasks.length)) screen.selected = null;
  saveWork(work, say);
  renderAll();
}

// Checks an edited instance with the core; says why when it is refused.
function checked(candidate) {
  try {
    return core.checkInstance(candidate);
  } catch (error) {
    say(`That edit was refused, and the instance is unchanged: ${errorText(error).replace(/^instance: /, '')}`, 'error');
    return null;
  }
}

function editInstance(candidate, message) {
  const instance = checked(candidate);
  if (!instance) return false;
  commit({ instance, plans: [], shown: -1, compare: -1 });
  if (message) say(message);
  return true;
}

function undo() {
  const previous = history.undo(work);
  if (!previous) return say('Nothing to undo.');
  work = previous;
  afterChange();
  say('Undone.');
}

function redo() {
  const next = history.redo(work);
  if (!next) return say('Nothing to redo.');
  work = next;
  afterChange();
  say('Redone.');
}

// ---------------------------------------------------------------- generating and links

function setupFromForm() {
  const number = (id) => Number($(id).value);
  return { preset: $('preset').value, structure: $('structure').value, tasks: number('tasks'), uavs: number('uavs'), range: number('range'), seed: number('seed') };
}

function fillForm(setup) {
  $('preset').value = setup.preset ?? '';
  $('structure').value = setup.structure;
  $('tasks').value = setup.tasks;
  $('uavs').value = setup.uavs;
  $('range').value = setup.range;
  $('seed').value = setup.seed;
}

function generateFrom(setup) {
  if (!Number.isInteger(setup.tasks) || setup.tasks < 1) throw new Error('Tasks must be a whole number of at least 1.');
  if (!Number.isInteger(setup.uavs) || setup.uavs < 1) throw new Error('UAVs must be a whole number of at least 1.');
  return core.generate(setup.structure, setup.tasks, setup.uavs, setup.range, setup.seed);
}

function setupToHash(setup) {
  const params = new URLSearchParams();
  if (setup.preset) params.set('preset', setup.preset);
  else for (const key of ['structure', 'tasks', 'uavs', 'range']) params.set(key, String(setup[key]));
  params.set('seed', String(setup.seed));
  return `#${params}`;
}

// The link for what is on the screen: the instance, and the plan shown with its round.
async function workLink() {
  const payload = { instance: core.instanceJson(work.instance) };
  const entry = shownPlan();
  if (entry) {
    payload.plan = core.planJson(entry.result.plan);
    payload.label = entry.label;
    payload.round = Math.floor(screen.t + 1e-9);
  }
  const url = new URL(location.href);
  url.hash = `w=${await deflated(JSON.stringify(payload))}`;
  return url.toString();
}

// The work a `#w=` link carries, checked by the core like an opened file.
async function workFromLink(code) {
  let payload;
  try {
    payload = JSON.parse(await inflated(code));
  } catch (error) {
    throw error instanceof SyntaxError ? new Error('The link is damaged: its data is not JSON.') : error;
  }
  if (typeof payload?.instance !== 'string') throw new Error('The link holds no instance.');
  const instance = core.parseInstance(payload.instance);
  const plans = [];
  if (typeof payload.plan === 'string') {
    const result = core.importPlan(instance, payload.plan);
    result.planningMs = NaN;
    plans.push({ label: `Shared: ${payload.label ?? 'plan'}`, solver: 'link', result });
  }
  return { work: { instance, plans, shown: plans.length - 1, compare: -1 }, round: Number(payload.round) || 0 };
}

function setupFromHash(hash) {
  const params = new URLSearchParams(hash.replace(/^#/, ''));
  if (!params.has('seed')) return null;
  const seed = Number(params.get('seed'));
  if (params.has('preset')) {
    const preset = presets.find((p) => p.name.toLowerCase() === params.get('preset').toLowerCase());
    if (!preset) throw new Error(`The link names an unknown preset "${params.get('preset')}".`);
    return { preset: preset.name, structure: preset.structure, tasks: preset.tasks, uavs: preset.uavs, range: preset.range, seed };
  }
  return { preset: '', structure: params.get('structure') ?? 'mixed', tasks: Number(params.get('tasks')), uavs: Number(params.get('uavs')), range: Number(params.get('range')), seed };
}

// ---------------------------------------------------------------- the planning worker

let worker = null;
function planningWorker() {
  if (!worker) {
    worker = new PlanningWorker();
    worker.backend = $('backend').value;
  }
  return worker;
}

function solverChoice() {
  const value = $('solver').value;
  const model = models.find((m) => `model:${m.id}` === value);
  return model ? { kind: 'model', model } : { kind: value };
}

function showProgress(p) {
  const bar = $('progress');
  const text = $('progress-text');
  bar.hidden = false;
  if (p.phase === 'code' || p.phase === 'download') {
    if (p.total > 0) {
      bar.max = p.total;
      bar.value = p.loaded;
    } else bar.removeAttribute('value');
    const what = p.phase === 'code' ? "the network's code (once)" : 'the model';
    text.textContent = `Loading ${what}: ${(p.loaded / 1e6).toFixed(1)}${p.total ? ` of ${(p.total / 1e6).toFixed(1)}` : ''} MB`;
  } else if (p.phase === 'load') {
    bar.removeAttribute('value');
    text.textContent = `Setting the model up on ${p.webgpu ? 'WebGPU' : 'the CPU'}…`;
  } else if (p.phase === 'plan') {
    bar.removeAttribute('value');
    text.textContent = `Planning on ${p.backend === 'webgpu' ? 'WebGPU' : 'the CPU'}…`;
  } else if (p.phase === 'search') {
    const limit = Number($('time-limit').value) * 1000;
    bar.max = limit;
    bar.value = Math.min(limit, p.elapsedMs);
    text.textContent = `Search: iteration ${p.iteration}, best reward ${p.bestReward.toFixed(1)}, ${(p.elapsedMs / 1000).toFixed(1)} s`;
  }
}

// The model's inspection (attention of every layer and head between every pair of nodes,
// and every round's probabilities) grows with the square of the tasks: 145 MB as JSON at 500
// tasks, and at 5,000 tasks it took the worker past wasm's 4 GB, where the plan alone takes
// 50 s and little memory. So it is asked for only up to this many tasks.
const INSPECTION_TASK_LIMIT = 300;

// Asks the worker for the inspection of a model's plan once the plan is on screen, and
// adds it to the plan's entry when it comes: the inspection of the plain greedy decoding of
// the instance, as the attention views show it, computed in the background.
async function inspectLater(entry, message) {
  try {
    const { inspection } = await planningWorker().request({ ...message, options: { samples: 0, symmetries: false, inspect: true } });
    entry.result.inspection = inspection;
  } catch (error) {
    entry.inspectionError = errorText(error);
  } finally {
    entry.inspecting = false;
  }
  if (shownPlan() === entry) {
    shownViews.node = null;
    shownViews.round = null;
    narrated = { entry: null, round: -1 };
    renderAll();
  }
}

async function plan() {
  if (!work.instance || planning) return;
  const instance = work.instance;
  const choice = solverChoice();
  let message;
  let label;
  if (choice.kind === 'model') {
    const sample = $('decoding').value === 'sample';
    const samples = sample ? Number($('samples').value) : 0;
    if (sample && !(Number.isInteger(samples) && samples >= 1)) return say('N must be a whole number of at least 1.', 'error');
    const symmetries = $('symmetries').checked;
    let beam;
    if ($('decoding').value === 'beam') {
      const width = Number($('beam-width').value);
      const expansion = Number($('beam-expansion').value);
      const whole = (x) => Number.isInteger(x) && x >= 1 && x <= 16;
      if (!whole(width) || !whole(expansion)) return say('The beam\'s width and expansion must be whole numbers from 1 to 16.', 'error');
      beam = `${width}x${expansion}`;
    }
    // The plan first, without its inspection, which is asked for once the plan is shown.
    message = { type: 'plan-model', url: new URL(choice.model.file, location.href).href, backend: $('backend').value, instance, options: { samples, symmetries, beam, inspect: false } };
    label = `${choice.model.label}${sample ? `, best of ${samples}` : ''}${beam ? `, beam ${beam.replace('x', ' × ')}` : ''}${symmetries ? ', ×8 symmetries' : ''}`;
  } else if (choice.kind === 'search') {
    const seconds = Number($('time-limit').value);
    if (!(seconds > 0)) return say('The time limit must be a positive number of seconds.', 'error');
    message = { type: 'solve', instance, request: { solver: 'search', seed: Number($('search-seed').value), timeLimitMs: seconds * 1000 } };
    label = `Search, ${seconds} s`;
  } else {
    message = { type: 'solve', instance, request: { solver: choice.kind, seed: 0 } };
    label = choice.kind === 'greedy' ? 'Greedy' : choice.kind;
  }
  planning = message;
  $('plan').disabled = true;
  $('cancel').hidden = false;
  $('progress-text').textContent = 'Planning…';
  say(`Planning with ${label}…`);
  try {
    const result = await planningWorker().request(message, showProgress);
    if (work.instance !== instance) {
      say('The instance changed while planning; that plan was for the old one and is not shown.', 'warning');
      return;
    }
    const entry = { label, solver: choice.kind, result };
    if (choice.kind === 'model' && instance.tasks.length <= INSPECTION_TASK_LIMIT) entry.inspecting = true;
    work = { ...work, plans: [...work.plans, entry], shown: work.plans.length, compare: work.compare };
    afterChange();
    if (entry.inspecting) inspectLater(entry, message);
    const backend = result.backend ? ` on ${result.backend === 'webgpu' ? 'WebGPU' : 'the CPU'}` : '';
    say(`${label}: ATCR ${result.report.metrics.atcr.toFixed(2)}% in ${result.planningMs.toFixed(0)} ms${backend}.`);
    if (result.backend) {
      const wanted = $('backend').value === 'auto';
      $('backend-label').textContent = `Model backend: ${result.backend === 'webgpu' ? 'WebGPU' : 'CPU (wasm)'}${wanted && result.backend !== 'webgpu' ? ' — this browser gave no WebGPU adapter' : ''}.`;
      $('backend-label').dataset.backend = result.backend;
    }
  } catch (error) {
    say(`Planning failed: ${errorText(error)}`, 'error');
  } finally {
    planning = null;
    $('plan').disabled = false;
    $('cancel').hidden = true;
    $('progress').hidden = true;
    $('progress-text').textContent = '';
  }
}

// ---------------------------------------------------------------- files

// Hands `data` (text or a Blob) to the browser as a file to save.
function download(name, data, type = 'application/json') {
  const url = URL.createObjectURL(data instanceof Blob ? data : new Blob([data], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

async function openInstance(file) {
  try {
    const instance = core.parseInstance(await file.text());
    commit({ instance, plans: [], shown: -1, compare: -1 });
    say(`Opened ${file.name}.`);
  } catch (error) {
    say(`${file.name}: ${errorText(error)} — the current work is unchanged.`, 'error');
  }
}

async function openPlan(file) {
  if (!work.instance) return;
  try {
    const result = core.importPlan(work.instance, await file.text());
    result.planningMs = NaN;
    work = { ...work, plans: [...work.plans, { label: `File ${file.name}`, solver: 'file', result }], shown: work.plans.length };
    afterChange();
    say(`Opened ${file.name}.`);
  } catch (error) {
    say(`${file.name}: ${errorText(error)} — the current work is unchanged.`, 'error');
  }
}

// ---------------------------------------------------------------- the map and editing

function editing() {
  return $('edit-mode').checked;
}

function onPointerDown(event) {
  if (!work.instance) return;
  const point = mapView.toMap(event);
  const node = mapView.nodeAt(work.instance, point);
  if (!editing()) {
    screen.selected = node;
    renderAll();
    return;
  }
  mapView.canvas.setPointerCapture(event.pointerId);
  if (event.shiftKey && node) {
    screen.drag = { kind: 'link', from: node, to: point };
  } else if (node != null) {
    screen.drag = { kind: 'move', node, moved: false };
    screen.selected = node;
  } else {
    const added = editInstance(edit.addTask(work.instance, point), null);
    if (added) {
      screen.selected = work.instance.tasks.length;
      say(`Added task ${screen.selected}.`);
    }
  }
  renderAll();
}

function onPointerMove(event) {
  const drag = screen.drag;
  if (!drag) {
    if (!work.instance) return;
    const node = mapView.nodeAt(work.instance, mapView.toMap(event));
    if (node !== screen.hover) {
      screen.hover = node;
      renderWhy();
    }
    return;
  }
  const point = mapView.toMap(event);
  if (drag.kind === 'link') drag.to = point;
  else {
    drag.moved = true;
    screen.preview = edit.moveNode(work.instance, drag.node, point);
  }
  drawMap();
}

function onPointerUp(event) {
  const drag = screen.drag;
  screen.drag = null;
  if (!drag) return;
  if (drag.kind === 'link') {
    const target = mapView.nodeAt(work.instance, mapView.toMap(event));
    if (target && target !== drag.from) {
      const { instance, added } = edit.toggleDependency(work.instance, drag.from, target);
      editInstance(instance, added ? `Task ${target} now needs task ${drag.from} first.` : `Removed the dependency ${drag.from} → ${target}.`);
    } else if (target === 0) say('The base takes no part in dependencies.', 'error');
  } else if (drag.moved && screen.preview) {
    const moved = screen.preview;
    screen.preview = null;
    editInstance(moved, drag.node === 0 ? 'Moved the base.' : `Moved task ${drag.node}.`);
  }
  screen.preview = null;
  renderAll();
}

function deleteSelected() {
  if (!editing()) return say('Turn on edit mode (E) to delete tasks.');
  if (!screen.selected) return say('Select a task first.');
  const id = screen.selected;
  if (editInstance(edit.deleteTask(work.instance, id), `Deleted task ${id}.`)) screen.selected = null;
  renderAll();
}

// ---------------------------------------------------------------- playback

const shownPlan = () => work.plans[work.shown] ?? null;

function rounds() {
  return lineOf(shownPlan())?.rounds ?? 0;
}

function setTime(t) {
  screen.t = Math.max(0, Math.min(rounds(), t));
  renderPlayback();
}

function play() {
  if (rounds() === 0) return;
  if (screen.playing) {
    screen.playing = false;
    renderPlayback();
    return;
  }
  if (screen.t >= rounds()) screen.t = 0;
  screen.playing = true;
  // Stepping through, play runs one round and stops at the next.
  const stop = screen.stepThrough ? Math.min(rounds(), Math.floor(screen.t + 1e-9) + 1) : rounds();
  let last = performance.now();
  // The clock is read here rather than taken from requestAnimationFrame's timestamp, which
  // may precede the moment play was pressed.
  const frame = () => {
    if (!screen.playing) return;
    const now = performance.now();
    const speed = Number($('speed').value);
    screen.t = Math.min(stop, screen.t + ((now - last) / 1000) * speed);
    last = now;
    if (screen.t >= stop) screen.playing = false;
    renderPlayback();
    if (screen.playing) requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
  renderPlayback();
}

// ---------------------------------------------------------------- rendering

// What the map shows now: the instance, the plan on screen and the one compared, the
// round, the selection and its highlights.
function mapState() {
  const instance = screen.preview ?? work.instance;
  const entry = shownPlan();
  const compare = work.plans[work.compare] && work.compare !== work.shown ? work.plans[work.compare] : null;
  return {
    instance,
    line: screen.preview ? null : lineOf(entry),
    compare: screen.preview ? null : lineOf(compare),
    t: screen.t,
    selected: screen.selected,
    labels: screen.labels,
    highlights: renderNodeView(entry?.result.inspection),
    history: screen.preview ? null : historyAttention(entry),
    story: screen.stepThrough && entry && !screen.preview ? storyAt(entry) : null,
    messages: screen.preview ? null : channelMessages(entry),
  };
}

// Each node's weighted message in the channel chosen for the map, in the layer shown
// (weight × message norm, as the task view lists them), or null.
function channelMessages(entry) {
  const inspection = entry?.result.inspection;
  if (!inspection || screen.cgaChannel < 0 || editing()) return null;
  const layer = inspection.layers[layerIndex(inspection)];
  const norms = layer?.message_norms?.[screen.cgaChannel];
  if (!norms) return null;
  const weight = layer.channel_weights[screen.cgaChannel];
  return norms.map((n) => n * weight);
}

// The round about to be played, for the step-through drawing.
function storyAt(entry) {
  try {
    return roundStory(entry, Math.floor(screen.t + 1e-9) + 1, statusesAt);
  } catch {
    return null;
  }
}

// The PHA weights of the round about to be played, when the round view shows them and its
// box asks for them on the map.
function historyAttention(entry) {
  const inspection = entry?.result.inspection;
  if (!inspection || !screen.phaOnMap || editing()) return null;
  // The round the round view shows (see renderRoundView), and only when it shows one.
  if (entry.result.source && entry.result.source.kind !== 'greedy') return null;
  const round = Math.max(1, Math.min(inspection.rounds.length, Math.floor(screen.t + 1e-9) || 1));
  const weights = inspection.rounds[round - 1]?.history_attention;
  return weights?.length ? weights : null;
}

function drawMap() {
  mapView.draw({
    ...mapState(),
    link: screen.drag?.kind === 'link' ? { from: screen.drag.from, to: screen.drag.to } : null,
  });
}

// Records the plan on screen from start to end as a WebM video and saves it.
async function saveAnimation() {
  const entry = shownPlan();
  if (!entry) return say('There is no plan to animate yet.');
  const button = $('save-webm');
  button.disabled = true;
  try {
    const view = { ...mapState(), compare: null };
    const video = await animationWebm(view, entry.label, mapView.size, (round, rounds) => {
      say(`Recording the animation: round ${round} of ${rounds}.`);
    });
    download(`${work.instance.name || 'instance'}-plan.webm`, video, 'video/webm');
    say('The animation is saved.');
  } catch (error) {
    say(`The animation could not be recorded: ${errorText(error)}`, 'error');
  } finally {
    button.disabled = false;
  }
}

// Saves the map at the round on screen, with its caption, as PNG or SVG.
async function savePicture(kind) {
  const view = mapState();
  const label = shownPlan()?.label ?? 'No plan';
  const name = `${work.instance.name || 'instance'}-round-${Math.floor(screen.t)}.${kind}`;
  try {
    if (kind === 'svg') download(name, pictureSvg(view, label, mapView.size), 'image/svg+xml');
    else download(name, await picturePng(view, label, mapView.size), 'image/png');
  } catch (error) {
    say(`The picture could not be made: ${errorText(error)}`, 'error');
  }
}

// What the views below the map last showed, so that the animation, which redraws the map
// every frame, rebuilds them only when what they show changes.
const shownViews = { node: null, highlights: null, round: null };

// The selected task's encoder view; returns its highlights for the map.
function renderNodeView(inspection) {
  const active = inspection && screen.selected != null && !editing();
  const layer = inspection ? layerIndex(inspection) : -1;
  const key = [inspection, layer, active ? screen.selected : null];
  if (shownViews.node && key.every((k, i) => k === shownViews.node[i])) return shownViews.highlights;
  shownViews.node = key;
  if (active) shownViews.highlights = renderNode($('node-view'), inspection, layer, screen.selected);
  else {
    shownViews.highlights = null;
    $('node-view').innerHTML = inspection ? '<p class="note">Click a task to see what the encoder does there.</p>' : '';
  }
  return shownViews.highlights;
}

function layerIndex(inspection) {
  const layers = inspection.layers.length;
  return screen.layer < 0 || screen.layer >= layers ? layers - 1 : screen.layer;
}

function renderPlayback() {
  const total = rounds();
  const round = Math.floor(screen.t + 1e-9);
  $('scrubber').max = String(total);
  $('scrubber').value = String(round);
  $('round-label').textContent = `Round ${round} of ${total}`;
  renderNarration();
  $('play').textContent = screen.playing ? 'Pause' : 'Play';
  const line = lineOf(shownPlan());
  const bars = $('range-bars');
  if (line && work.instance) {
    bars.innerHTML = work.instance.uavs
      .map((uav, u) => {
        const left = remainingAt(line, u, screen.t);
        const share = Math.max(0, Math.min(1, left / uav.range));
        return `<div class="range-bar"><span class="name" style="color:${colour(u)}">UAV ${u}</span><span class="track"><span style="width:${(100 * share).toFixed(1)}%;background:${colour(u)}"></span></span><span class="value">${left.toFixed(3)} / ${uav.range}</span></div>`;
      })
      .join('');
  } else bars.innerHTML = '';
  renderRoundView();
  renderWhy();
  drawMap();
}

// ---------------------------------------------------------------- why (a task at a round)

// The core's statuses of every task before the round after the one shown, for the shown
// plan; computed once per plan and round.
let whyCache = { entry: null, round: -1, statuses: null };

function statusesAt(entry, round) {
  if (whyCache.entry !== entry || whyCache.round !== round) {
    whyCache = { entry, round, statuses: core.explainRound(work.instance, entry.result.plan, round) };
  }
  return whyCache.statuses;
}

let narrated = { entry: null, round: -1 };

function renderNarration() {
  const line = $('narration');
  const entry = shownPlan();
  const round = Math.floor(screen.t + 1e-9) + 1;
  if (narrated.entry === entry && narrated.round === round) return;
  narrated = { entry, round };
  if (!entry || !work.instance) {
    line.textContent = '';
    return;
  }
  try {
    line.textContent = narration(entry, round, statusesAt);
  } catch (error) {
    line.textContent = `No narration: ${errorText(error)}`;
  }
}

function renderWhy() {
  const line = $('why');
  const entry = shownPlan();
  const task = screen.hover || screen.selected;
  if (!entry || !work.instance || editing()) {
    line.textContent = '';
    return;
  }
  if (!task) {
    line.textContent = 'Point at a task (or tap it) to see why it is or is not taken.';
    return;
  }
  const round = Math.floor(screen.t + 1e-9) + 1;
  try {
    line.textContent = whyText(task, statusesAt(entry, round)[task - 1], round);
  } catch (error) {
    line.textContent = `No explanation: ${errorText(error)}`;
  }
}

function renderRoundView() {
  const entry = shownPlan();
  const inspection = entry?.result.inspection;
  const container = $('round-view');
  if (!inspection) return;
  const round = Math.max(1, Math.min(inspection.rounds.length, Math.floor(screen.t + 1e-9) || 1));
  const key = [entry.result, round, screen.pick];
  if (shownViews.round && key.every((k, i) => k === shownViews.round[i])) return;
  shownViews.round = key;
  if (entry.result.source && entry.result.source.kind !== 'greedy') {
    const source = entry.result.source;
    const of = source.k ? ` of symmetry ${source.k}` : '';
    const from = { symmetry: `symmetry ${source.k} of the square`, sample: `sample ${source.index + 1}${of}`, beam: `the beam search${of}` }[source.kind];
    container.innerHTML = `<p class="note">The kept plan came from ${from}; the attention shown is that of the plain greedy decoding, whose rounds differ from this plan's, so no per-round decision is shown.</p>`;
    return;
  }
  renderRound(container, inspection, round, screen.pick);
  container.querySelectorAll('button[data-pick]').forEach((b) => b.addEventListener('click', () => {
    screen.pick = Number(b.dataset.pick);
    renderRoundView();
  }));
  // Pointing at a cell of the decision heatmap says what it holds: the pair's probability,
  // or why the pair is masked.
  const canvas = container.querySelector('canvas.heatmap');
  const view = inspection.rounds[round - 1];
  if (canvas && view?.picks.length) {
    const why = document.createElement('p');
    why.className = 'caption';
    why.id = 'heatmap-why';
    why.textContent = 'Point at a cell to see its probability, or why the pair is masked.';
    canvas.after(why);
    canvas.addEventListener('pointermove', (event) => {
      const pick = view.picks[Math.min(screen.pick, view.picks.length - 1)];
      const rect = canvas.getBoundingClientRect();
      const columns = pick.probabilities[0].length;
      const j = Math.floor(((event.clientX - rect.left) / rect.width) * columns);
      const u = Math.floor(((event.clientY - rect.top) / rect.height) * pick.probabilities.length);
      if (u < 0 || j < 0 || u >= pick.probabilities.length || j >= columns) return;
      let statuses = null;
      try {
        statuses = statusesAt(entry, round);
      } catch {
        statuses = null;
      }
      why.textContent = pairText(u, j, pick, view.picks, statuses);
    });
  }
  const onMap = container.querySelector('#pha-on-map');
  if (onMap) {
    onMap.checked = screen.phaOnMap;
    onMap.addEventListener('change', () => {
      screen.phaOnMap = onMap.checked;
      drawMap();
    });
  }
}

function renderInstancePanel() {
  const instance = work.instance;
  if (!instance) return;
  const deps = instance.dependencies.length;
  $('instance-summary').textContent = `${instance.name || 'unnamed'}: ${instance.tasks.length} tasks, ${deps} dependencies, ${instance.uavs.length} UAVs.`;
  $('uav-count').value = instance.uavs.length;
  const ranges = $('uav-ranges');
  ranges.innerHTML = instance.uavs.map((u, i) => `<label style="color:${colour(i)}">UAV ${i} range <input type="number" min="0.01" step="any" data-uav="${i}" value="${u.range}"></label>`).join('');
  ranges.querySelectorAll('input').forEach((input) => input.addEventListener('change', () => {
    const range = Number(input.value);
    editInstance(edit.setRange(work.instance, Number(input.dataset.uav), range), `UAV ${input.dataset.uav} now has range ${range}.`);
  }));
  const selected = screen.selected;
  $('reward-label').hidden = !(editing() && selected);
  if (editing() && selected) $('reward').value = instance.tasks[selected - 1].reward;
  $('undo').disabled = history.past.length === 0;
  $('redo').disabled = history.future.length === 0;
  $('delete-task').disabled = !(editing() && selected);
  $('map').classList.toggle('editing', editing());
}

function renderResults() {
  const body = $('results').querySelector('tbody');
  body.innerHTML = work.plans
    .map((p, i) => {
      const m = p.result.report.metrics;
      const time = Number.isFinite(p.result.planningMs) ? `${p.result.planningMs.toFixed(0)} ms` : '—';
      return `<tr data-plan="${i}"><td><input type="radio" name="show" value="${i}" ${i === work.shown ? 'checked' : ''} aria-label="Show ${p.label}"></td>`
        + `<td><input type="radio" name="compare" value="${i}" ${i === work.compare ? 'checked' : ''} aria-label="Compare with ${p.label}"></td>`
        + `<td>${p.label}${p.result.backend ? ` <small>(${p.result.backend})</small>` : ''}</td><td class="atcr">${m.atcr.toFixed(2)}%</td><td>${m.tasks_done} of ${m.tasks}</td><td>${m.rounds}</td><td>${time}</td></tr>`;
    })
    .join('');
  if (work.plans.length > 1) body.insertAdjacentHTML('beforeend', '<tr><td></td><td><input type="radio" name="compare" value="-1" aria-label="Compare with nothing"></td><td colspan="5">no comparison</td></tr>');
  body.querySelectorAll('input[name=show]').forEach((r) => r.addEventListener('change', () => {
    work = { ...work, shown: Number(r.value) };
    afterChange();
  }));
  body.querySelectorAll('input[name=compare]').forEach((r) => r.addEventListener('change', () => {
    work = { ...work, compare: Number(r.value) };
    afterChange({ keepTime: true });
  }));
  const entry = shownPlan();
  const distances = $('distances');
  if (!entry) {
    distances.innerHTML = '';
    return;
  }
  const m = entry.result.report.metrics;
  const other = work.plans[work.compare] && work.compare !== work.shown ? work.plans[work.compare] : null;
  const versus = other ? ` Compared with ${other.label}: ${(m.atcr - other.result.report.metrics.atcr >= 0 ? '+' : '')}${(m.atcr - other.result.report.metrics.atcr).toFixed(2)} points ATCR, ${m.tasks_done - other.result.report.metrics.tasks_done >= 0 ? '+' : ''}${m.tasks_done - other.result.report.metrics.tasks_done} tasks.` : '';
  distances.innerHTML = `<p id="result-summary"><strong>${entry.label}</strong>: ATCR ${m.atcr.toFixed(2)}%, ${m.tasks_done} of ${m.tasks} tasks, ${m.rounds} rounds.${versus}</p>`
    + `<ul>${m.distance.map((d, u) => `<li style="color:${colour(u)}">UAV ${u}: distance ${d.toFixed(3)} of ${work.instance.uavs[u].range}</li>`).join('')}</ul>`;
}

function renderAttention() {
  const inspection = shownPlan()?.result.inspection;
  $('attention').hidden = Boolean(inspection);
  $('attention-detail').hidden = !inspection;
  if (!inspection) {
    const tasks = work.instance?.tasks.length ?? 0;
    const entry = shownPlan();
    $('attention').innerHTML = entry?.solver !== 'model'
      ? '<p class="note">Plan with a model to see its attention.</p>'
      : entry.inspecting
        ? '<p class="note" id="inspecting">Computing the attention views of this plan…</p>'
      : entry.inspectionError
        ? `<p class="note">The attention views could not be computed: ${entry.inspectionError}</p>`
      : tasks > INSPECTION_TASK_LIMIT
        ? `<p class="note">The attention views are computed for instances of up to ${INSPECTION_TASK_LIMIT} tasks: they grow with the square of the tasks, and this instance has ${tasks}. The plan itself has no such limit.</p>`
        : '<p class="note">The attention of this plan was not kept (it is not stored across reloads when the browser\'s storage is short); plan again to see it.</p>';
    return;
  }
  const select = $('layer');
  select.innerHTML = inspection.layers.map((_, l) => `<option value="${l}">${l + 1}</option>`).join('');
  select.value = String(layerIndex(inspection));
  const channel = $('cga-on-map');
  channel.innerHTML = '<option value="-1">none</option>' + inspection.channels.map((name, c) => `<option value="${c}">${name}</option>`).join('');
  if (screen.cgaChannel >= inspection.channels.length) screen.cgaChannel = -1;
  channel.value = String(screen.cgaChannel);
  renderLayers($('layers'), inspection);
}

function renderAll() {
  renderInstancePanel();
  renderResults();
  renderAttention();
  renderPlayback();
}

// ---------------------------------------------------------------- wiring

function wire() {
  $('preset').addEventListener('change', () => {
    const preset = presets.find((p) => p.name === $('preset').value);
    if (preset) fillForm({ ...preset, preset: preset.name, seed: Number($('seed').value) });
  });
  for (const id of ['structure', 'tasks', 'uavs', 'range']) $(id).addEventListener('input', () => ($('preset').value = ''));
  $('generate-form').addEventListener('submit', (event) => {
    event.preventDefault();
    try {
      const setup = setupFromForm();
      const instance = generateFrom(setup);
      commit({ instance, plans: [], shown: -1, compare: -1 });
      say(`Generated ${instance.name}.`);
    } catch (error) {
      say(`Could not generate: ${errorText(error)}`, 'error');
    }
  });
  $('share').addEventListener('click', async () => {
    if (!work.instance) return;
    let link;
    try {
      link = await workLink();
    } catch (error) {
      say(`Could not make a link: ${errorText(error)}`, 'error');
      return;
    }
    const field = $('share-url');
    if (link.length > LINK_LIMIT) {
      field.hidden = true;
      say(`This instance is too large for a link (${link.length.toLocaleString('en')} characters after compression; a link holds up to ${LINK_LIMIT.toLocaleString('en')}). Save it as a file instead.`, 'warning');
      return;
    }
    field.hidden = false;
    field.value = link;
    field.select();
    const what = shownPlan() ? `this instance and its plan at round ${Math.floor(screen.t + 1e-9)}` : 'this instance';
    navigator.clipboard?.writeText(link).then(() => say(`Link copied: it opens ${what}.`), () => say(`The link below opens ${what}: copy it from the field.`));
  });
  $('edit-mode').addEventListener('change', () => {
    screen.drag = null;
    renderAll();
  });
  $('new-drawing').addEventListener('click', () => {
    if (editInstance(edit.emptyInstance(), 'A new, empty instance: turn on edit mode and click the map to add tasks (undo brings the old one back).')) {
      $('edit-mode').checked = true;
      renderAll();
    }
  });
  $('undo').addEventListener('click', undo);
  $('redo').addEventListener('click', redo);
  $('delete-task').addEventListener('click', deleteSelected);
  $('reward').addEventListener('change', () => {
    if (screen.selected) editInstance(edit.setReward(work.instance, screen.selected, Number($('reward').value)), `Task ${screen.selected} now has reward ${$('reward').value}.`);
  });
  $('uav-count').addEventListener('change', () => {
    const count = Number($('uav-count').value);
    if (!Number.isInteger(count) || count < 1) return say('The number of UAVs must be a whole number of at least 1.', 'error');
    editInstance(edit.setUavCount(work.instance, count), `The team now has ${count} UAVs.`);
  });
  $('instance-file').addEventListener('change', async (event) => {
    const file = event.target.files[0];
    if (file) await openInstance(file);
    event.target.value = '';
  });
  $('plan-file').addEventListener('change', async (event) => {
    const file = event.target.files[0];
    if (file) await openPlan(file);
    event.target.value = '';
  });
  $('export-instance').addEventListener('click', () => {
    try {
      download(`${work.instance.name || 'instance'}.json`, core.instanceJson(work.instance));
    } catch (error) {
      say(errorText(error), 'error');
    }
  });
  $('step-through').addEventListener('change', (event) => {
    screen.stepThrough = event.target.checked;
    renderPlayback();
  });
  $('save-png').addEventListener('click', () => savePicture('png'));
  $('save-svg').addEventListener('click', () => savePicture('svg'));
  $('save-webm').addEventListener('click', saveAnimation);
  $('export-plan').addEventListener('click', () => {
    const entry = shownPlan();
    if (!entry) return say('There is no plan to save yet.');
    download(`${work.instance.name || 'instance'}-plan.json`, core.planJson(entry.result.plan));
  });

  const canvas = $('map');
  canvas.addEventListener('pointerdown', onPointerDown);
  canvas.addEventListener('pointermove', onPointerMove);
  canvas.addEventListener('pointerleave', () => {
    screen.hover = null;
    renderWhy();
  });
  canvas.addEventListener('pointerup', onPointerUp);
  canvas.addEventListener('pointercancel', () => {
    screen.drag = null;
    screen.preview = null;
    drawMap();
  });

  $('solver').addEventListener('change', renderSolverOptions);
  $('decoding').addEventListener('change', renderSolverOptions);
  $('backend').addEventListener('change', () => {
    // The device is chosen once per worker: a new worker picks the new backend.
    if (worker && worker.backend !== $('backend').value) {
      worker.restart('the backend changed');
      worker.backend = $('backend').value;
    }
  });
  $('plan').addEventListener('click', plan);
  $('cancel').addEventListener('click', () => {
    worker?.restart('cancelled');
  });

  $('start').addEventListener('click', () => setTime(0));
  $('end').addEventListener('click', () => setTime(rounds()));
  $('back').addEventListener('click', () => setTime(Math.ceil(screen.t - 1e-9) - 1));
  $('forward').addEventListener('click', () => setTime(Math.floor(screen.t + 1e-9) + 1));
  $('play').addEventListener('click', play);
  $('scrubber').addEventListener('input', () => {
    screen.playing = false;
    setTime(Number($('scrubber').value));
  });
  $('layer').addEventListener('change', () => {
    screen.layer = Number($('layer').value);
    drawMap();
  });
  $('cga-on-map').addEventListener('change', () => {
    screen.cgaChannel = Number($('cga-on-map').value);
    drawMap();
  });

  document.addEventListener('keydown', (event) => {
    const typing = ['INPUT', 'SELECT', 'TEXTAREA'].includes(event.target.tagName) && event.target.type !== 'range' && event.target.type !== 'checkbox' && event.target.type !== 'radio';
    if (typing) return;
    const key = event.key;
    const ctrl = event.ctrlKey || event.metaKey;
    if (ctrl && key.toLowerCase() === 'z') {
      event.preventDefault();
      return event.shiftKey ? redo() : undo();
    }
    if (ctrl && key.toLowerCase() === 'y') {
      event.preventDefault();
      return redo();
    }
    if (ctrl || event.altKey) return;
    if (key === ' ') {
      event.preventDefault();
      play();
    } else if (key === 'ArrowRight') {
      event.preventDefault();
      setTime(Math.floor(screen.t + 1e-9) + 1);
    } else if (key === 'ArrowLeft') {
      event.preventDefault();
      setTime(Math.ceil(screen.t - 1e-9) - 1);
    } else if (key === 'Home' || key === 'End') {
      // The player's keys, not the page's: without this the page scrolls to its top or end.
      event.preventDefault();
      setTime(key === 'Home' ? 0 : rounds());
    } else if (key === 'e' || key === 'E') {
      $('edit-mode').checked = !$('edit-mode').checked;
      screen.drag = null;
      renderAll();
    } else if (key === 'l' || key === 'L') {
      screen.labels = !screen.labels;
      drawMap();
    } else if (key === 'Delete' || key === 'Backspace') {
      event.preventDefault();
      deleteSelected();
    }
  });
}

function renderSolverOptions() {
  const choice = solverChoice();
  $('model-options').hidden = choice.kind !== 'model';
  $('search-options').hidden = choice.kind !== 'search';
  $('samples-label').hidden = $('decoding').value !== 'sample';
  $('beam-label').hidden = $('decoding').value !== 'beam';
}

// Opens what a link carries: the work itself (`#w=...`, from Share), or a generated setup
// (`#preset=T50U3&seed=8`, or `#structure=...&tasks=...&uavs=...&range=...&seed=...`). The
// work it replaces stays one undo away; a damaged link changes nothing.
async function openLink(previous) {
  if (location.hash.startsWith('#w=')) {
    try {
      const shared = await workFromLink(location.hash.slice(3));
      if (previous) history.record(previous);
      work = shared.work;
      screen.t = Math.max(0, Math.min(rounds(), shared.round));
      const name = work.instance.name ? `instance ${work.instance.name}` : 'instance';
      const what = work.plans.length ? `${name} with its plan at round ${Math.floor(screen.t)}` : name;
      say(previous ? `Opened the shared ${what}; your earlier work is one undo away (Ctrl+Z).` : `Opened the shared ${what}.`);
      return true;
    } catch (error) {
      say(`${errorText(error)} Your work is unchanged.`, 'error');
      return false;
    }
  }
  let setup = null;
  try {
    setup = location.hash ? setupFromHash(location.hash) : null;
  } catch (error) {
    say(errorText(error), 'error');
  }
  if (!setup) return false;
  fillForm(setup);
  screen.t = 0;
  screen.playing = false;
  try {
    const instance = generateFrom(setup);
    if (previous) history.record(previous);
    work = { instance, plans: [], shown: -1, compare: -1 };
    say(previous ? `Opened the shared setup ${instance.name}; your earlier work is one undo away (Ctrl+Z).` : `Opened the shared setup ${instance.name}.`);
    return true;
  } catch (error) {
    say(`The link's setup could not be generated: ${errorText(error)}`, 'error');
    return false;
  }
}

async function main() {
  mapView = new MapView($('map'));
  say('Loading the planner…');
  try {
    await init();
  } catch (error) {
    say(`The planner could not load (${errorText(error)}). Build it with the README's main command, which writes pkg/.`, 'error');
    return;
  }
  presets = core.presets();
  $('preset').insertAdjacentHTML('beforeend', presets.map((p) => `<option value="${p.name}">${p.name}</option>`).join(''));
  try {
    const response = await fetch('models/index.json');
    if (!response.ok) throw new Error(`models/index.json: ${response.status} ${response.statusText}`);
    models = (await response.json()).models;
  } catch (error) {
    say(`No trained models found (${errorText(error)}); the classical solvers still work.`, 'warning');
  }
  $('solver').innerHTML = models.map((m) => `<option value="model:${m.id}">${m.label} (model)</option>`).join('')
    + '<option value="greedy">Greedy (nearest open task)</option><option value="search">Search (LNS, time limit)</option>';
  wire();
  renderSolverOptions();

  const stored = restoreWork(core.checkInstance, say, errorText);
  const linked = await openLink(stored);
  // A link pasted into this tab changes only the hash: open it the same way.
  window.addEventListener('hashchange', async () => {
    if (await openLink(work.instance ? work : null)) afterChange({ keepTime: true });
  });
  if (!work.instance && stored) {
    work = stored;
    if ($('status').className !== 'warning') say('Your work from the last visit is back.');
  }
  if (!work.instance) {
    fillForm(DEFAULT_SETUP);
    work = { instance: generateFrom(DEFAULT_SETUP), plans: [], shown: -1, compare: -1 };
    say('Ready: generate or draw an instance, then plan it.');
  }
  afterChange({ keepTime: linked });
  // Offline once served: the service worker keeps the last copy of every file.
  navigator.serviceWorker?.register('sw.js').catch((error) => console.warn(`no offline copy: ${errorText(error)}`));
  document.body.dataset.ready = 'true';
}

main();
