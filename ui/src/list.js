// The job list: filters (status, time), totals per status, live status and progress.
//
// The first page is polled with If-None-Match (a 304 costs the server almost nothing); the
// jobs still queued or running are followed by their events stream for smooth progress, a
// few at a time (a browser keeps about six connections per host).
import { followEvents, getBlob, getJSON } from './api.js';
import { showTotals } from './header.js';
import { renderUpload } from './upload.js';
import { bytes, errorBox, FINAL, h, progressBar, setProgress, STATUSES, statusBadge, when } from './util.js';

const POLL_MS = 3000;
const MAX_STREAMS = 4;
const SINCE = { '': 'any time', '1h': 'last hour', '24h': 'last 24 hours', '7d': 'last 7 days' };
const SINCE_MS = { '1h': 3600e3, '24h': 86400e3, '7d': 7 * 86400e3 };

const previews = new Map(); // job id -> object URL of its preview PNG (kept across pages)

export function renderJobList(root, { status, since }) {
  const rows = new Map(); // job id -> { job, tr }
  const streams = new Map(); // job id -> stop()
  let stopped = false;
  let timer = null;
  let nextCursor = null;

  const query = (cursor) => {
    const p = new URLSearchParams();
    if (status) p.set('status', status);
    if (SINCE_MS[since]) {
      // whole minutes, so that the URL (and its ETag) stays the same between polls
      const t = Math.floor((Date.now() - SINCE_MS[since]) / 60e3) * 60e3;
      p.set('created_after', new Date(t).toISOString());
    }
    p.set('limit', '50');
    if (cursor) p.set('cursor', cursor);
    return `/v1/jobs?${p}`;
  };

  const link = (changes) => {
    const p = new URLSearchParams();
    const next = { status, since, ...changes };
    if (next.status) p.set('status', next.status);
    if (next.since) p.set('since', next.since);
    return `#/${p.size ? `?${p}` : ''}`;
  };

  const tbody = h('tbody');
  const more = h('button.secondary', { type: 'button', hidden: true, onclick: () => loadMore() }, 'Older jobs');
  const message = h('div.message');
  const empty = h('tr.empty', {}, h('td', { colSpan: 7 }, 'No jobs yet: drop a mesh above.'));

  root.replaceChildren(
    h('h1.visually-hidden', {}, 'Jobs'),
    h('div.upload-slot'),
    h(
      'div.filters',
      {},
      h(
        'nav.status-filter',
        { 'aria-label': 'Filter by status' },
        h(`a${!status ? '.active' : ''}`, { href: link({ status: '' }) }, 'all'),
        STATUSES.map((s) => h(`a.status-${s}${status === s ? '.active' : ''}`, { href: link({ status: s }), dataset: { status: s } }, s)),
      ),
      h(
        'select#since',
        { 'aria-label': 'Created', onchange: (e) => (location.hash = link({ since: e.target.value })) },
        Object.entries(SINCE).map(([value, label]) => h('option', { value, selected: value === since }, label)),
      ),
    ),
    message,
    h(
      'table.jobs#jobs',
      {},
      h('thead', {}, h('tr', {}, h('th', {}, 'Preview'), h('th', {}, 'File'), h('th', {}, 'Status'), h('th', {}, 'Progress'), h('th', {}, 'Result'), h('th', {}, 'Size'), h('th', {}, 'Created'))),
      tbody,
    ),
    more,
  );
  renderUpload(root.querySelector('.upload-slot'), {
    onSubmitted: (job) => {
      if (!status || status === job.status) upsert(job, true);
      refresh();
    },
  });

  function summaryText(job) {
    if (job.error) return h('span.err', { title: job.error.message }, job.error.code);
    const s = job.summary;
    if (!s) return job.mode === 'analyze' ? 'analyze' : '';
    const parts = [s.repair_status.replace('_', ' ')];
    if (s.matches) parts.push(`${s.matches} match${s.matches === 1 ? '' : 'es'}`);
    if (s.holes) parts.push(`${s.holes} hole${s.holes === 1 ? '' : 's'}`);
    if (s.flips) parts.push(`${s.flips} flipped`);
    return parts.join(' · ');
  }

  function thumb(job) {
    const img = h('img.thumb', { alt: '', width: 128, height: 64, loading: 'lazy' });
    if (!job.links.preview) return h('div.thumb.none');
    if (previews.has(job.id)) img.src = previews.get(job.id);
    else {
      getBlob(job.links.preview)
        .then((blob) => {
          const url = URL.createObjectURL(blob);
          previews.set(job.id, url);
          img.src = url;
        })
        .catch(() => img.replaceWith(h('div.thumb.none')));
    }
    return img;
  }

  function rowFor(job) {
    return h(
      'tr.job',
      { dataset: { jobId: job.id, status: job.status }, onclick: (e) => e.target.closest('a') || (location.hash = `#/jobs/${job.id}`) },
      h('td.preview', {}, thumb(job)),
      h('td.file', {}, h('a', { href: `#/jobs/${job.id}` }, job.upload.filename || job.id.slice(0, 8))),
      h('td.status', {}, statusBadge(job.status)),
      h('td.progress-cell', {}, progressBar(job.progress, job.status), h('small.stage', {}, FINAL.has(job.status) ? '' : job.stage || '')),
      h('td.summary', {}, summaryText(job)),
      h('td.size', {}, bytes(job.upload.size)),
      h('td.created', { title: job.created_at }, when(job.created_at)),
    );
  }

  function upsert(job, atTop = false) {
    const old = rows.get(job.id);
    const tr = rowFor(job);
    if (old) old.tr.replaceWith(tr);
    else if (atTop) tbody.prepend(tr);
    else tbody.append(tr);
    rows.set(job.id, { job, tr });
    empty.remove();
  }

  /** Apply an event of the job's stream to its row. */
  function onEvent(id, event) {
    const row = rows.get(id);
    if (!row) return;
    const { tr } = row;
    if (event.type === 'job') {
      upsert(event.data);
      streams.get(id)?.();
      streams.delete(id);
      refresh();
      manageStreams();
      return;
    }
    if (event.type === 'status') {
      row.job = { ...row.job, status: event.data.status };
      tr.dataset.status = event.data.status;
      tr.querySelector('td.status').replaceChildren(statusBadge(event.data.status));
    }
    if (event.type === 'stage' || event.type === 'progress') {
      row.job = { ...row.job, stage: event.data.stage ?? row.job.stage, progress: event.data.progress ?? row.job.progress };
      tr.querySelector('.stage').textContent = row.job.stage || '';
    }
    setProgress(tr.querySelector('.progress'), row.job.progress, row.job.status);
  }

  function manageStreams() {
    if (stopped) return;
    const live = [...rows.values()].filter((r) => !FINAL.has(r.job.status)).slice(0, MAX_STREAMS).map((r) => r.job.id);
    for (const [id, stop] of streams) {
      if (!live.includes(id)) {
        stop();
        streams.delete(id);
      }
    }
    for (const id of live) {
      if (!streams.has(id)) streams.set(id, followEvents(`/v1/jobs/${id}/events`, (e) => onEvent(id, e)));
    }
  }

  async function refresh() {
    clearTimeout(timer);
    try {
      const { data, changed } = await getJSON(query());
      if (stopped) return;
      message.replaceChildren();
      showTotals(data.totals, status);
      if (changed) {
        // the first page as the server has it, then the older rows loaded by "Older jobs"
        const page = new Set(data.items.map((j) => j.id));
        const older = [...rows.values()].filter((r) => !page.has(r.job.id) && isOlder(r.job, data.items));
        const previous = new Map(rows);
        rows.clear();
        tbody.replaceChildren();
        for (const job of data.items) {
          const prev = previous.get(job.id);
          if (prev && sameRow(prev.job, job)) {
            rows.set(job.id, prev);
            tbody.append(prev.tr);
          } else upsert(job);
        }
        for (const r of older) {
          rows.set(r.job.id, r);
          tbody.append(r.tr);
        }
        if (!older.length) {
          nextCursor = data.next_cursor;
          more.hidden = !nextCursor;
        }
        if (!rows.size) tbody.append(empty);
      }
      manageStreams();
    } catch (err) {
      if (!stopped) message.replaceChildren(errorBox(err));
    }
    if (!stopped) timer = setTimeout(refresh, POLL_MS);
  }

  async function loadMore() {
    if (!nextCursor) return;
    try {
      const { data } = await getJSON(query(nextCursor));
      for (const job of data.items) if (!rows.has(job.id)) upsert(job);
      nextCursor = data.next_cursor;
      more.hidden = !nextCursor;
    } catch (err) {
      message.replaceChildren(errorBox(err));
    }
  }

  showTotals(null, status);
  refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
    for (const stop of streams.values()) stop();
  };
}

function isOlder(job, page) {
  const last = page[page.length - 1];
  return last && job.created_at < last.created_at;
}

function sameRow(a, b) {
  // the events stream may have moved a row ahead of the polled page; either way redraw on change
  return a.status === b.status && a.progress === b.progress && a.stage === b.stage && !!a.links.preview === !!b.links.preview;
}
