// A plan's timeline, read from its trace (`c2t-trace/1`, made by the core's MDP, so the
// page never recomputes a leg): where each UAV stands after each round, the range it has
// left, which tasks are done, and which UAV did each.

// The UAVs' colours: Okabe and Ito's palette, which stays distinct under the common forms of
// colour blindness (its yellow, too light on the white map, is left out), then two darker
// tones for teams of seven and eight.
export const COLOURS = ['#0072B2', '#D55E00', '#009E73', '#E69F00', '#CC79A7', '#56B4E9', '#6B4E16', '#3F3F46'];
export const colour = (u) => COLOURS[u % COLOURS.length];

// Round 0 is the start: every UAV at the base with its full range.
export function timeline(instance, trace) {
  const positions = [instance.uavs.map(() => instance.base)];
  const remaining = [instance.uavs.map((u) => u.range)];
  const done = [new Map()]; // task id -> UAV that did it
  for (const round of trace.rounds) {
    positions.push(round.uavs.map((u) => u.pos));
    remaining.push(round.uavs.map((u) => u.remaining));
    const now = new Map(done[done.length - 1]);
    for (const [uav, node] of round.assignments) if (round.completed.includes(node)) now.set(node, uav);
    done.push(now);
  }
  return { rounds: trace.rounds.length, positions, remaining, done };
}

// Where UAV u stands at a fractional round t (between the rounds' positions).
export function positionAt(line, u, t) {
  const r = Math.max(0, Math.min(line.rounds, Math.floor(t)));
  const f = Math.min(1, Math.max(0, t - r));
  const a = line.positions[r][u];
  const b = line.positions[Math.min(line.rounds, r + 1)][u];
  return [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
}

export function remainingAt(line, u, t) {
  const r = Math.max(0, Math.min(line.rounds, Math.floor(t)));
  const f = Math.min(1, Math.max(0, t - r));
  const a = line.remaining[r][u];
  const b = line.remaining[Math.min(line.rounds, r + 1)][u];
  return a + f * (b - a);
}

// The prerequisites of every task, indexed by task id (index 0 unused).
export function prerequisites(instance) {
  const lists = Array.from({ length: instance.tasks.length + 1 }, () => []);
  for (const [a, b] of instance.dependencies) lists[b].push(a);
  return lists;
}
