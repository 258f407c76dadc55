// The work kept in the browser's localStorage between visits.
//
// Saving never loses work quietly: the whole work if it fits, else without the attention
// views (large), else the instance alone, each time saying what was left out. An entry
// that cannot be read back is kept aside under its own key rather than overwritten.

export const STORAGE_KEY = 'c2t.work.v1';

// Saves `work`; `say(text, kind)` reports what could not be kept.
export function saveWork(work, say) {
  if (!work.instance) return;
  const plans = (keepInspection) => work.plans.map((p) => ({ ...p, inspecting: undefined, result: keepInspection ? p.result : { ...p.result, inspection: undefined } }));
  const attempts = [
    () => ({ ...work, plans: plans(true) }),
    () => ({ ...work, plans: plans(false) }),
    () => ({ instance: work.instance, plans: [], shown: -1, compare: -1 }),
  ];
  for (const [i, attempt] of attempts.entries()) {
    try {
      localStorage.setItem(STORAGE_KEY, JSON.stringify(attempt()));
      if (i === 2 && work.plans.length > 0) say('The browser\'s storage is full: after a reload only the instance will be back, not its plans.', 'warning');
      return;
    } catch {
      // Too large for the storage: try a smaller form.
    }
  }
  say('The browser would not store the instance; save it to a file (Save instance) to keep it.', 'warning');
}

// The saved work, its instance checked by `checkInstance` (the core's), or null when
// there is none or it cannot be read (then kept aside, and `say` tells where).
export function restoreWork(checkInstance, say, errorText) {
  const text = localStorage.getItem(STORAGE_KEY);
  if (!text) return null;
  try {
    const stored = JSON.parse(text);
    const instance = checkInstance(stored.instance);
    const plans = Array.isArray(stored.plans) ? stored.plans.filter((p) => p?.result?.trace && p?.result?.plan) : [];
    return { instance, plans, shown: Math.min(stored.shown ?? -1, plans.length - 1), compare: Math.min(stored.compare ?? -1, plans.length - 1) };
  } catch (error) {
    localStorage.setItem(`${STORAGE_KEY}.unreadable`, text);
    say(`The work saved in this browser could not be read (${errorText(error)}); it is kept under "${STORAGE_KEY}.unreadable".`, 'warning');
    return null;
  }
}
