// The page's state: the user's work (an instance and its plans) with undo and redo, what
// the screen shows beside it, the status line, and the catalogue of presets and models.
// Nothing here draws: after every change `afterChange` saves the work and calls the
// renderer the page registered with `onRender`.
import * as core from '../pkg/core/c2t_web.js';
import * as edit from './editor.js';
import { timeline } from './timeline.js';
import { saveWork } from './storage.js';

export const $ = (id) => document.getElementById(id);

// The user's work. Plans belong to the instance they were made for; an edit starts a new
// state whose plans are empty, and undo brings the old instance back with its plans.
// Other modules read it (the binding is live) and replace it with `setWork`.
export let work = { instance: null, plans: [], shown: -1, compare: -1 };
export const history = new edit.History();
// What is on screen, not part of the work.
export const screen = { t: 0, playing: false, selected: null, hover: null, labels: false, pick: 0, layer: -1, drag: null, preview: null, phaOnMap: true, stepThrough: false, cgaChannel: -1 };
// The presets and the trained models the page offers, filled in once at start.
export const catalogue = { presets: [], models: [] };
// The map's view (map.js), made once at start.
export let mapView = null;
const lines = new WeakMap(); // plan result -> timeline
let render = () => {};

// The model's inspection (attention of every layer and head between every pair of nodes,
// and every round's probabilities) grows with the square of the tasks: 145 MB as JSON at 500
// tasks, and at 5,000 tasks it took the worker past wasm's 4 GB, where the plan alone takes
// 50 s and little memory. So it is asked for only up to this many tasks.
export const INSPECTION_TASK_LIMIT = 300;

// Replaces the work without recording it for undo; the caller calls `afterChange`.
export function setWork(next) {
  work = next;
}

export function setMapView(view) {
  mapView = view;
}

// Sets what `afterChange` calls to redraw the page.
export function onRender(renderer) {
  render = renderer;
}

// ---------------------------------------------------------------- messages

export function say(text, kind = 'info') {
  const status = $('status');
  status.textContent = text;
  status.className = kind;
}

export function errorText(error) {
  return error?.message ?? String(error);
}

// ---------------------------------------------------------------- work and history

export function lineOf(entry) {
  if (!entry) return null;
  if (!lines.has(entry.result)) lines.set(entry.result, timeline(work.instance, entry.result.trace));
  return lines.get(entry.result);
}

// Replaces the work, recording the old one for undo.
export function commit(next) {
  history.record(work);
  work = next;
  afterChange();
}

export function afterChange({ keepTime = false } = {}) {
  if (!keepTime) {
    screen.t = 0;
    screen.playing = false;
  }
  if (screen.selected != null && (!work.instance || screen.selected > work.instance.tasks.length)) screen.selected = null;
  saveWork(work, say);
  render();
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

export function editInstance(candidate, message) {
  const instance = checked(candidate);
  if (!instance) return false;
  commit({ instance, plans: [], shown: -1, compare: -1 });
  if (message) say(message);
  return true;
}

export function undo() {
  const previous = history.undo(work);
  if (!previous) return say('Nothing to undo.');
  work = previous;
  afterChange();
  say('Undone.');
}

export function redo() {
  const next = history.redo(work);
  if (!next) return say('Nothing to redo.');
  work = next;
  afterChange();
  say('Redone.');
}

export const shownPlan = () => work.plans[work.shown] ?? null;

export function rounds() {
  return lineOf(shownPlan())?.rounds ?? 0;
}

// Whether the map edits the instance (edit mode) rather than inspecting the plan.
export function editing() {
  return $('edit-mode').checked;
}
