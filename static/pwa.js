// Installable app: register the service worker (sw.js) and hand it the files this page
// loaded, so the whole shell opens offline. Browsers offer service workers only on a secure
// origin (https, or localhost): on plain http over the LAN the page works, without offline.
export async function registerOffline() {
  if (!("serviceWorker" in navigator)) return null;
  const reg = await navigator.serviceWorker.register("sw.js");
  await navigator.serviceWorker.ready;
  const files = performance.getEntriesByType("resource").map((e) => e.name);
  files.push(location.href);
  const worker = navigator.serviceWorker.controller || reg.active;
  if (worker) worker.postMessage({ cache: files });
  return reg;
}

window.__pwa = registerOffline().catch((e) => {
  console.warn("offline app not available:", e);
  return null;
});
