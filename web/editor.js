// Editing an instance by hand: each operation returns a new instance object (in the
// shape of `c2t-instance/1`) and leaves its input untouched, so that undo is a stack of
// snapshots. Whether the result is a valid instance (a cycle, a bad range) is for the
// core to say: the page passes every edit through `checkInstance` before keeping it.

export const FORMAT = 'c2t-instance/1';
const round6 = (v) => Math.round(v * 1e6) / 1e6;
const point = ([x, y]) => [round6(x), round6(y)];

export function emptyInstance() {
  return { format: FORMAT, name: 'drawn', base: [0.5, 0.5], tasks: [], dependencies: [], uavs: [{ range: 2 }, { range: 2 }] };
}

function copy(instance) {
  return {
    format: FORMAT,
    name: instance.name ?? '',
    base: [...instance.base],
    tasks: instance.tasks.map((t) => ({ pos: [...t.pos], reward: t.reward })),
    dependencies: instance.dependencies.map(([a, b]) => [a, b]),
    uavs: instance.uavs.map((u) => ({ range: u.range })),
  };
}

export function addTask(instance, pos, reward = 1) {
  const next = copy(instance);
  next.tasks.push({ pos: point(pos), reward });
  return next;
}

export function moveNode(instance, node, pos) {
  const next = copy(instance);
  if (node === 0) next.base = point(pos);
  else next.tasks[node - 1].pos = point(pos);
  return next;
}

// Removes a task, its dependencies, and renumbers the tasks after it.
export function deleteTask(instance, id) {
  const next = copy(instance);
  next.tasks.splice(id - 1, 1);
  const renumber = (t) => (t > id ? t - 1 : t);
  next.dependencies = next.dependencies.filter(([a, b]) => a !== id && b !== id).map(([a, b]) => [renumber(a), renumber(b)]);
  return next;
}

// Adds the dependency `prerequisite -> dependent`, or removes it if it is there.
export function toggleDependency(instance, prerequisite, dependent) {
  const next = copy(instance);
  const at = next.dependencies.findIndex(([a, b]) => a === prerequisite && b === dependent);
  if (at >= 0) {
    next.dependencies.splice(at, 1);
    return { instance: next, added: false };
  }
  next.dependencies.push([prerequisite, dependent]);
  return { instance: next, added: true };
}

export function setReward(instance, id, reward) {
  const next = copy(instance);
  next.tasks[id - 1].reward = reward;
  return next;
}

// Sets the number of UAVs; new UAVs get the last UAV's range.
export function setUavCount(instance, count) {
  const next = copy(instance);
  const range = next.uavs.length > 0 ? next.uavs[next.uavs.length - 1].range : 2;
  next.uavs = Array.from({ length: count }, (_, u) => next.uavs[u] ?? { range });
  return next;
}

export function setRange(instance, uav, range) {
  const next = copy(instance);
  next.uavs[uav].range = range;
  return next;
}

export function rename(instance, name) {
  const next = copy(instance);
  next.name = name;
  return next;
}

// Undo and redo over snapshots of the page's work ({instance, plans}).
export class History {
  constructor(limit = 200) {
    this.limit = limit;
    this.past = [];
    this.future = [];
  }

  // Records `current` before it is replaced by a new state.
  record(current) {
    this.past.push(current);
    if (this.past.length > this.limit) this.past.shift();
    this.future = [];
  }

  undo(current) {
    if (this.past.length === 0) return null;
    this.future.push(current);
    return this.past.pop();
  }

  redo(current) {
    if (this.future.length === 0) return null;
    this.past.push(current);
    return this.future.pop();
  }
}
