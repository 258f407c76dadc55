// Instances from the generator's settings, and the page's links: the form, `#preset=...`
// and `#structure=...` setups, and `#w=...` links that carry the work itself.
import * as core from '../pkg/core/c2t_web.js';
import { deflated, inflated } from './links.js';
import { $, catalogue, errorText, history, rounds, say, screen, setWork, shownPlan, work } from './state.js';

export const DEFAULT_SETUP = { preset: 'T50U3', structure: 'mixed', tasks: 50, uavs: 3, range: 1.8, seed: 1 };

export function setupFromForm() {
  const number = (id) => Number($(id).value);
  return { preset: $('preset').value, structure: $('structure').value, tasks: number('tasks'), uavs: number('uavs'), range: number('range'), seed: number('seed') };
}

export function fillForm(setup) {
  $('preset').value = setup.preset ?? '';
  $('structure').value = setup.structure;
  $('tasks').value = setup.tasks;
  $('uavs').value = setup.uavs;
  $('range').value = setup.range;
  $('seed').value = setup.seed;
}

export function generateFrom(setup) {
  if (!Number.isInteger(setup.tasks) || setup.tasks < 1) throw new Error('Tasks must be a whole number of at least 1.');
  if (!Number.isInteger(setup.uavs) || setup.uavs < 1) throw new Error('UAVs must be a whole number of at least 1.');
  return core.generate(setup.structure, setup.tasks, setup.uavs, setup.range, setup.seed);
}

// The link for what is on the screen: the instance, and the plan shown with its round.
export async function workLink() {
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
    const preset = catalogue.presets.find((p) => p.name.toLowerCase() === params.get('preset').toLowerCase());
    if (!preset) throw new Error(`The link names an unknown preset "${params.get('preset')}".`);
    return { preset: preset.name, structure: preset.structure, tasks: preset.tasks, uavs: preset.uavs, range: preset.range, seed };
  }
  return { preset: '', structure: params.get('structure') ?? 'mixed', tasks: Number(params.get('tasks')), uavs: Number(params.get('uavs')), range: Number(params.get('range')), seed };
}

// Opens what a link carries: the work itself (`#w=...`, from Share), or a generated setup
// (`#preset=T50U3&seed=8`, or `#structure=...&tasks=...&uavs=...&range=...&seed=...`). The
// work it replaces stays one undo away; a damaged link changes nothing.
export async function openLink(previous) {
  if (location.hash.startsWith('#w=')) {
    try {
      const shared = await workFromLink(location.hash.slice(3));
      if (previous) history.record(previous);
      setWork(shared.work);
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
    setWork({ instance, plans: [], shown: -1, compare: -1 });
    say(previous ? `Opened the shared setup ${instance.name}; your earlier work is one undo away (Ctrl+Z).` : `Opened the shared setup ${instance.name}.`);
    return true;
  } catch (error) {
    say(`The link's setup could not be generated: ${errorText(error)}`, 'error');
    return false;
  }
}
