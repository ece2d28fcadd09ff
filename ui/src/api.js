// The public /v1 API, as any client would use it: the API key from session storage as
// X-API-Key, conditional GETs (If-None-Match → 304) and the events stream read with fetch
// (EventSource cannot send a header).

const KEY = 'printprep.apiKey';

export function apiKey() {
  return sessionStorage.getItem(KEY) || '';
}

export function setApiKey(key) {
  if (key) sessionStorage.setItem(KEY, key);
  else sessionStorage.removeItem(KEY);
  etags.clear();
}

export class ApiError extends Error {
  constructor(status, code, message) {
    super(message || code || `HTTP ${status}`);
    this.status = status;
    this.code = code;
  }
}

const unauthorizedListeners = new Set();

/** Call `listener()` whenever the server answers 401 (no key, or a wrong one). */
export function onUnauthorized(listener) {
  unauthorizedListeners.add(listener);
  return () => unauthorizedListeners.delete(listener);
}

function headers(extra = {}) {
  const h = { ...extra };
  const key = apiKey();
  if (key) h['X-API-Key'] = key;
  return h;
}

async function failure(res) {
  let code, message;
  try {
    ({ code, message } = await res.json());
  } catch {
    message = res.statusText;
  }
  if (res.status === 401) unauthorizedListeners.forEach((l) => l());
  return new ApiError(res.status, code, message);
}

// url -> { etag, body }: what the last 200 said, for If-None-Match
const etags = new Map();

/**
 * GET a JSON resource, revalidated with its ETag: `{ data, changed }`, where `changed` is
 * false when the server answered 304 (the body is the one it sent before).
 */
export async function getJSON(url, { signal } = {}) {
  const cached = etags.get(url);
  const res = await fetch(url, {
    headers: headers(cached ? { 'If-None-Match': cached.etag, Accept: 'application/json' } : { Accept: 'application/json' }),
    cache: 'no-store',
    signal,
  });
  if (res.status === 304 && cached) return { data: cached.body, changed: false };
  if (!res.ok) throw await failure(res);
  const body = await res.json();
  const etag = res.headers.get('ETag');
  if (etag) {
    if (etags.size > 500) etags.delete(etags.keys().next().value);
    etags.set(url, { etag, body });
  }
  return { data: body, changed: true };
}

export async function getBytes(url, { signal } = {}) {
  const res = await fetch(url, { headers: headers(), signal });
  if (!res.ok) throw await failure(res);
  return res.arrayBuffer();
}

export async function getBlob(url, { signal } = {}) {
  const res = await fetch(url, { headers: headers(), signal });
  if (!res.ok) throw await failure(res);
  return res.blob();
}

/** Fetch a file with the key and hand it to the browser as a download. */
export async function download(url, fallbackName) {
  const res = await fetch(url, { headers: headers() });
  if (!res.ok) throw await failure(res);
  const disposition = res.headers.get('Content-Disposition') || '';
  const match = /filename\*?=(?:UTF-8'')?"?([^";]+)"?/i.exec(disposition);
  const name = match ? decodeURIComponent(match[1]) : fallbackName;
  const href = URL.createObjectURL(await res.blob());
  const a = Object.assign(document.createElement('a'), { href, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(href), 10_000);
}

export async function deleteJob(url) {
  const res = await fetch(url, { method: 'DELETE', headers: headers() });
  if (!res.ok) throw await failure(res);
  return res.status === 204 ? null : res.json();
}

/**
 * Submit a mesh as multipart (the file and the options as fields). XMLHttpRequest rather
 * than fetch for its upload progress. Resolves to the job (202).
 */
export function submitJob(file, options, onProgress) {
  return new Promise((resolve, reject) => {
    const form = new FormData();
    form.append('file', file, file.name);
    for (const [name, value] of Object.entries(options)) {
      for (const v of [].concat(value)) form.append(name, String(v));
    }
    const xhr = new XMLHttpRequest();
    xhr.open('POST', '/v1/jobs');
    for (const [name, value] of Object.entries(headers({ Accept: 'application/json' }))) xhr.setRequestHeader(name, value);
    xhr.upload.onprogress = (e) => e.lengthComputable && onProgress?.(e.loaded / e.total);
    xhr.onerror = () => reject(new ApiError(0, 'network', 'the upload did not reach the server'));
    xhr.onload = () => {
      let body = {};
      try {
        body = JSON.parse(xhr.responseText);
      } catch {
        /* not JSON */
      }
      if (xhr.status === 202) return resolve(body);
      if (xhr.status === 401) unauthorizedListeners.forEach((l) => l());
      reject(new ApiError(xhr.status, body.code, body.message || xhr.statusText));
    };
    xhr.send(form);
  });
}

/**
 * Follow a job's server-sent events (GET /v1/jobs/{id}/events) with fetch streaming.
 * `onEvent({ type, data, id })` for each event; reconnects with Last-Event-ID when the
 * connection drops before the final `job` event, so nothing is missed. Returns a function
 * that stops it.
 */
export function followEvents(url, onEvent, { onError } = {}) {
  const controller = new AbortController();
  let lastId = null;
  let retryMs = 1000;
  let done = false;

  const run = async () => {
    while (!done && !controller.signal.aborted) {
      try {
        const h = headers({ Accept: 'text/event-stream' });
        if (lastId) h['Last-Event-ID'] = lastId;
        const res = await fetch(url, { headers: h, cache: 'no-store', signal: controller.signal });
        if (!res.ok) {
          const err = await failure(res);
          if (res.status < 500) {
            done = true;
            onError?.(err);
            return;
          }
          throw err;
        }
        for await (const event of parseEventStream(res.body, controller.signal)) {
          if (event.retry) retryMs = event.retry;
          if (event.id != null) lastId = event.id;
          if (!event.type && event.data === undefined) continue;
          onEvent(event);
          if (event.type === 'job') done = true;
        }
      } catch (err) {
        if (controller.signal.aborted) return;
        onError?.(err);
      }
      if (!done) await sleep(retryMs, controller.signal);
    }
  };
  run();
  return () => controller.abort();
}

async function* parseEventStream(body, signal) {
  const reader = body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = '';
  let event = { type: '', data: undefined, id: null, retry: 0 };
  try {
    for (;;) {
      const { value, done } = await reader.read();
      if (done || signal.aborted) return;
      buffer += value;
      let nl;
      while ((nl = buffer.search(/\r\n|\r|\n/)) >= 0) {
        const line = buffer.slice(0, nl);
        buffer = buffer.slice(nl + (buffer.startsWith('\r\n', nl) ? 2 : 1));
        if (line === '') {
          if (event.data !== undefined || event.id != null || event.retry) {
            yield { ...event, data: event.data === undefined ? undefined : parseData(event.data) };
          }
          event = { type: '', data: undefined, id: null, retry: 0 };
          continue;
        }
        if (line.startsWith(':')) continue; // a comment: the server's keep-alive
        const colon = line.indexOf(':');
        const field = colon < 0 ? line : line.slice(0, colon);
        const value = colon < 0 ? '' : line.slice(colon + 1).replace(/^ /, '');
        if (field === 'event') event.type = value;
        else if (field === 'data') event.data = event.data === undefined ? value : `${event.data}\n${value}`;
        else if (field === 'id') event.id = value;
        else if (field === 'retry' && /^\d+$/.test(value)) event.retry = Number(value);
      }
    }
  } finally {
    reader.cancel().catch(() => {});
  }
}

function parseData(text) {
  try {
    return JSON.parse(text);
  } catch {
    return text;
  }
}

function sleep(ms, signal) {
  return new Promise((resolve) => {
    const t = setTimeout(resolve, ms);
    signal.addEventListener('abort', () => {
      clearTimeout(t);
      resolve();
    });
  });
}
