// The page's side of the planning worker (web/worker.js): requests by id, with progress
// on the way, a fresh worker when one fails, and a restart that stops whatever runs.

export class PlanningWorker {
  constructor() {
    this.next = 1;
    this.pending = new Map();
    this.start();
  }

  start() {
    this.worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    this.worker.onmessage = ({ data }) => {
      const request = this.pending.get(data.id);
      if (!request) return;
      if (data.progress) return request.progress(data.progress);
      this.pending.delete(data.id);
      if (data.ok) request.resolve(data.result);
      else request.reject(new Error(data.error));
    };
    // A panic leaves the module unusable: report it, and start a fresh worker.
    this.worker.onerror = (event) => {
      this.failAll(new Error(`the planning worker failed: ${event.message ?? 'unknown error'}`));
      this.worker.terminate();
      this.start();
    };
  }

  failAll(error) {
    for (const request of this.pending.values()) request.reject(error);
    this.pending.clear();
  }

  request(message, progress = () => {}) {
    const id = this.next++;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject, progress });
      this.worker.postMessage({ id, ...message });
    });
  }

  // Stops whatever runs; the models are loaded again on the next request.
  restart(reason) {
    this.worker.terminate();
    this.failAll(new Error(reason));
    this.start();
  }
}
