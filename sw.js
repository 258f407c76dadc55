// The planner's service worker: network first, the last copy from the cache when the
// server is gone, so that the page (its modules, the wasm and the models) keeps working
// offline once it has been served. Network first, so that a rebuilt pkg/ or a retrained
// model is never hidden behind a stale copy while the server runs.
const CACHE = 'c2t-planner';

self.addEventListener('install', () => self.skipWaiting());
self.addEventListener('activate', (event) => event.waitUntil(self.clients.claim()));

self.addEventListener('fetch', (event) => {
  const request = event.request;
  if (request.method !== 'GET' || new URL(request.url).origin !== self.location.origin) return;
  event.respondWith(
    fetch(request)
      .then((response) => {
        if (response.ok) {
          const copy = response.clone();
          event.waitUntil(caches.open(CACHE).then((cache) => cache.put(request, copy)));
        }
        return response;
      })
      .catch(async () => (await caches.match(request, { ignoreSearch: true })) ?? Response.error()),
  );
});
