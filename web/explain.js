// The sentences that explain a plan: why a task is or is not taken at a round (from the
// core's statuses, `explainRound`), and one line narrating each round.

export const list = (items) => (items.length <= 1 ? String(items[0]) : `${items.slice(0, -1).join(', ')} and ${items[items.length - 1]}`);

export function reasonText(reason) {
  switch (reason.reason) {
    case 'locked':
      return `it needs task${reason.missing.length > 1 ? 's' : ''} ${list(reason.missing)} done first`;
    case 'out_of_range':
      return `UAV ${reason.uav} would need ${reason.needed.toFixed(3)} of range to fly there and home, and has ${reason.remaining.toFixed(3)} left`;
    case 'returned':
      return `UAV ${reason.uav} is back at the base`;
    case 'unknown':
      return 'the team has not seen it yet';
    default:
      return reason.reason.replaceAll('_', ' ');
  }
}

// One sentence on why the task is or is not taken in the round after the one shown.
export function whyText(task, status, round) {
  switch (status.state) {
    case 'done':
      return `Task ${task} was done by UAV ${status.uav} in round ${status.round}.`;
    case 'taken':
      return `Task ${task} is taken by UAV ${status.uav} in round ${round}.`;
    case 'open':
      return `Task ${task} is open to UAV ${list(status.uavs)} in round ${round}, and the plan takes it with none of them.`;
    default: {
      const returned = status.reasons.filter((r) => r.reason === 'returned');
      const reasons = returned.length === status.reasons.length ? ['every UAV is back at the base'] : status.reasons.filter((r) => r.reason !== 'returned').map(reasonText);
      return `Task ${task} cannot be taken in round ${round}: ${reasons.join('; ')}.`;
    }
  }
}

// One sentence on the round about to be played (the one after the round shown): each UAV's
// move, with the model's probability of it when the plan is a model's, and a task that
// waits for prerequisites, preferring one whose prerequisite is taken in this round.
// What the round about to be played does: each UAV's move with the model's probability of
// it (when the plan is a model's), and a task that waits for prerequisites, preferring one
// whose prerequisite is taken in this round. `null` after the last round.
export function roundStory(entry, round, statusesAt) {
  const { trace } = entry.result;
  if (round > trace.rounds.length) return null;
  const step = trace.rounds[round - 1];
  const picks = entry.result.inspection?.rounds?.[round - 1]?.picks ?? [];
  const moves = step.assignments.map(([uav, node]) => {
    const pick = picks.find((k) => k.uav === uav && k.node === node);
    return { uav, node, p: pick ? pick.probabilities[uav][node] : null };
  });
  const taking = new Set(step.assignments.map(([, node]) => node));
  const locked = statusesAt(entry, round)
    .map((status, k) => ({ task: k + 1, missing: status.state === 'held' ? status.reasons.find((r) => r.reason === 'locked')?.missing : null }))
    .filter((held) => held.missing);
  const waits = locked.find((held) => held.missing.some((m) => taking.has(m))) ?? locked[0] ?? null;
  return { round, moves, waits, waiting: locked.length };
}

// The round about to be played in one sentence.
export function narration(entry, round, statusesAt) {
  const story = roundStory(entry, round, statusesAt);
  if (!story) {
    const m = entry.result.report.metrics;
    return `The plan is over after ${entry.result.trace.rounds.length} rounds: ${m.tasks_done} of ${m.tasks} tasks done, ATCR ${m.atcr.toFixed(2)}%.`;
  }
  const moves = story.moves.map(({ uav, node, p }) => `${node === 0 ? `UAV ${uav} heads home` : `UAV ${uav} takes task ${node}`}${p === null ? '' : ` (p ${p.toFixed(2)})`}`);
  const { waits } = story;
  const rest = waits
    ? `; task ${waits.task} waits for task${waits.missing.length > 1 ? 's' : ''} ${list(waits.missing)}`
      + (story.waiting > 1 ? `, one of ${story.waiting} tasks waiting for prerequisites` : '')
    : '';
  return `Round ${round}: ${list(moves)}${rest}.`;
}

// Why the decision heatmap shows what it shows for the pair (UAV u, node j) before a pick:
// its probability when the pair was open, else the reason it was masked, from the picks
// already made in the round and the core's statuses at the round's start. With
// `returnWhenStuck` the model sends a UAV home only when no task is open to it
// (`return_when_stuck`), so its base is also closed while one is.
export function pairText(u, j, pick, picks, statuses, returnWhenStuck = false) {
  const node = j === 0 ? 'the base' : `task ${j}`;
  const p = pick.probabilities[u]?.[j];
  if (p > 1e-7) return `UAV ${u} → ${node}: p = ${p.toFixed(3)} before this pick.`;
  const before = picks.slice(0, picks.indexOf(pick));
  const own = before.find((k) => k.uav === u);
  if (own) return `UAV ${u} → ${node}: masked, UAV ${u} already has ${own.node === 0 ? 'the base' : `task ${own.node}`} this round.`;
  const taken = j !== 0 && before.find((k) => k.node === j);
  if (taken) return `UAV ${u} → ${node}: masked, UAV ${taken.uav} takes ${node} this round.`;
  if (j === 0) {
    const open = (pick.probabilities[u] ?? []).slice(1).some((q) => q > 1e-7);
    if (returnWhenStuck && open) return `UAV ${u} → the base: masked, a task is still open to UAV ${u}, and this model sends a UAV home only when none is.`;
    return `UAV ${u} → the base: masked, UAV ${u} is back at the base.`;
  }
  const status = statuses?.[j - 1];
  switch (status?.state) {
    case 'done':
      return `UAV ${u} → ${node}: masked, UAV ${status.uav} did it in round ${status.round}.`;
    case 'held': {
      const reasons = status.reasons.filter((r) => r.uav === undefined || r.uav === u);
      return `UAV ${u} → ${node}: masked, ${(reasons.length ? reasons : status.reasons).map(reasonText).join('; ')}.`;
    }
    case 'open':
    case 'taken':
      return `UAV ${u} → ${node}: masked for UAV ${u}, which has not the range left to fly there and home or is back at the base.`;
    default:
      return `UAV ${u} → ${node}: masked.`;
  }
}
