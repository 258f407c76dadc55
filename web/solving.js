// Planning from the page: the solver the form chooses, the request to the planning worker
// with its progress, the plan added to the work, and the model's attention views asked for
// once the plan is on screen.
import { PlanningWorker } from './planning.js';
import { forgetViews, renderAll } from './render.js';
import { $, INSPECTION_TASK_LIMIT, afterChange, catalogue, errorText, say, setWork, shownPlan, work } from './state.js';

let worker = null;
let planning = null; // the request in flight, if any

function planningWorker() {
  if (!worker) {
    worker = new PlanningWorker();
    worker.backend = $('backend').value;
  }
  return worker;
}

function solverChoice() {
  const value = $('solver').value;
  const model = catalogue.models.find((m) => `model:${m.id}` === value);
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

// Asks the worker for the inspection of a model's plan once the plan is on screen, and
// adds it to the plan's entry when it comes: the inspection of the plain greedy decoding of
// the instance, as the attention views show it, computed in the background.
async function inspectLater(entry, message) {
  try {
    const { inspection } = await planningWorker().request({ ...message, searchMs: 0, options: { samples: 0, symmetries: false, inspect: true } });
    entry.result.inspection = inspection;
  } catch (error) {
    entry.inspectionError = errorText(error);
  } finally {
    entry.inspecting = false;
  }
  if (shownPlan() === entry) {
    forgetViews();
    renderAll();
  }
}

export async function plan() {
  if (!work.instance || planning) return;
  const instance = work.instance;
  const choice = solverChoice();
  let message;
  let label;
  if (choice.kind === 'model') {
    const sample = $('decoding').value === 'sample';
    const samples = sample ? Number($('samples').value) : 0;
    if (sample && !(Number.isInteger(samples) && samples >= 1)) return say('N must be a whole number of at least 1.', 'error');
    const temperature = sample ? Number($('temperature').value) : 1;
    if (!(temperature > 0 && Number.isFinite(temperature))) return say('The temperature must be a positive number.', 'error');
    const symmetries = $('symmetries').checked;
    let beam;
    if ($('decoding').value === 'beam') {
      const width = Number($('beam-width').value);
      const expansion = Number($('beam-expansion').value);
      const whole = (x) => Number.isInteger(x) && x >= 1 && x <= 16;
      if (!whole(width) || !whole(expansion)) return say('The beam\'s width and expansion must be whole numbers from 1 to 16.', 'error');
      beam = `${width}x${expansion}`;
    }
    const searchSeconds = Number($('then-search').value);
    if (!(searchSeconds >= 0)) return say('The search after the model takes a time of 0 seconds or more.', 'error');
    // The plan first, without its inspection, which is asked for once the plan is shown.
    message = { type: 'plan-model', url: new URL(choice.model.file, location.href).href, backend: $('backend').value, instance, options: { samples, temperature, symmetries, beam, inspect: false }, searchMs: searchSeconds * 1000 };
    label = `${choice.model.label}${sample ? `, best of ${samples}${temperature !== 1 ? ` at temperature ${temperature}` : ''}` : ''}${beam ? `, beam ${beam.replace('x', ' × ')}` : ''}${symmetries ? ', ×8 symmetries' : ''}${searchSeconds > 0 ? `, then the search ${searchSeconds} s` : ''}`;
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
    setWork({ ...work, plans: [...work.plans, entry], shown: work.plans.length, compare: work.compare });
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

// A new worker for the backend the form names, if it differs from the running worker's:
// the device is chosen once per worker.
export function changeBackend() {
  if (worker && worker.backend !== $('backend').value) {
    worker.restart('the backend changed');
    worker.backend = $('backend').value;
  }
}

// Stops whatever the worker runs.
export function cancelPlanning() {
  worker?.restart('cancelled');
}

export function renderSolverOptions() {
  const choice = solverChoice();
  $('model-options').hidden = choice.kind !== 'model';
  $('search-options').hidden = choice.kind !== 'search';
  $('samples-label').hidden = $('decoding').value !== 'sample';
  $('beam-label').hidden = $('decoding').value !== 'beam';
}
