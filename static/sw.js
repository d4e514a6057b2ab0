// The pendant's service worker: the page's own files (its shell) load even when the server
// cannot be reached, so the page opens and says the server is offline instead of a browser
// error page. Network first: a reachable server always serves its current files.
// Never cached: the API, the WebSocket, the 3D view (/viser/), the API docs, health checks:
// an arm's state from a cache would be a lie.
const CACHE = "armpendant-shell-v1";
const SHELL = ["./", "index.html", "pendant.css", "app.js", "manifest.webmanifest",
               "icons/icon.svg", "icons/icon-192.png", "icons/icon-512.png"];
const SHELL_FILE = /\.(html|js|css|svg|png|webmanifest)$/;
const NEVER = /^\/(api|ws|viser|docs|redoc|openapi\.json|healthz)(\/|$|\?)/;

function cacheable(url) {
  const u = new URL(url, self.location.href);
  if (u.origin !== self.location.origin || NEVER.test(u.pathname)) return false;
  return u.pathname === "/" || SHELL_FILE.test(u.pathname);
}

async function store(request, response) {
  if (response.ok && response.type === "basic") {
    const cache = await caches.open(CACHE);
    await cache.put(request, response.clone());
  }
  return response;
}

self.addEventListener("install", (event) => {
  event.waitUntil(caches.open(CACHE).then((c) => c.addAll(SHELL)).then(() => self.skipWaiting()));
});

self.addEventListener("activate", (event) => {
  event.waitUntil((async () => {
    for (const name of await caches.keys()) if (name !== CACHE) await caches.delete(name);
    await self.clients.claim();
  })());
});

// The page tells the worker which of its files it loaded (modules the shell list does not
// name), so all of them are there for an offline start.
self.addEventListener("message", (event) => {
  const urls = (event.data && event.data.cache) || [];
  event.waitUntil((async () => {
    const cache = await caches.open(CACHE);
    for (const url of urls.filter(cacheable)) {
      if (!(await cache.match(url))) {
        try { await store(new Request(url), await fetch(url)); } catch (e) { /* offline */ }
      }
    }
    if (event.source) event.source.postMessage({ cached: true });
  })());
});

self.addEventListener("fetch", (event) => {
  const req = event.request;
  if (req.method !== "GET" || !cacheable(req.url)) return; // straight to the network
  event.respondWith((async () => {
    try {
      return await store(req, await fetch(req));
    } catch (e) {
      const hit = await caches.match(req, { ignoreSearch: true });
      if (hit) return hit;
      if (req.mode === "navigate") {
        const shell = await caches.match("index.html");
        if (shell) return shell;
      }
      throw e;
    }
  })());
});
