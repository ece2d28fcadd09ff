// A job's page: its status live from the events stream, the 3D viewer (input and result,
// the overlay highlighted), the report as tables, and the downloads.
import { deleteJob, download, followEvents, getBlob, getBytes, getJSON } from './api.js';
import { renderReport } from './report.js';
import { bytes, errorBox, FINAL, h, progressBar, seconds, setProgress, statusBadge, when } from './util.js';

const KIND_LABELS = { original: 'input surface', stitch: 'stitched (matches)', hole: 'hole fills', flipped: 'flipped', intersection: 'intersection cuts', solidify: 'solidified (level set)' };

export function renderJobPage(root, id) {
  let stopEvents = null;
  let viewer = null;
  let disposed = false;
  const head = h('section.job-head');
  const body = h('div.job-body');
  root.replaceChildren(h('p.back', {}, h('a', { href: '#/' }, '← all jobs')), head, body);

  const showHead = (job) => {
    const times = [
      ['created', when(job.created_at)],
      job.timings?.queue_wait != null ? ['waited', seconds(job.timings.queue_wait)] : null,
      job.timings?.run != null ? ['ran', seconds(job.timings.run)] : null,
    ].filter(Boolean);
    head.replaceChildren(
      h('h1', {}, job.upload.filename || job.id),
      h(
        'div.job-status',
        {},
        statusBadge(job.status),
        progressBar(job.progress, job.status),
        h('span.stage#job-stage', {}, FINAL.has(job.status) ? '' : job.stage || ''),
      ),
      h(
        'p.meta',
        {},
        `${job.mode} · ${job.upload.format} · ${bytes(job.upload.size)}`,
        times.map(([k, v]) => ` · ${k} ${v}`),
        job.attempts > 1 ? ` · ${job.attempts} attempts` : '',
      ),
      ...(job.error ? [errorBox(job.error)] : []),
      downloads(job),
    );
  };

  const downloads = (job) => {
    const stem = (job.upload.filename || 'mesh').replace(/\.[^.]*$/, '');
    const item = (label, url, name) => h('button.secondary', { type: 'button', onclick: () => download(url, name).catch((e) => alert(e.message)) }, label);
    const l = job.links;
    return h(
      'div.downloads',
      {},
      l.result ? job.formats.map((f) => item(`result .${f}`, `${l.result}?format=${f}`, `${stem}.repaired.${f}`)) : null,
      l.report ? item('report .json', l.report, `${stem}.report.json`) : null,
      l.overlay ? item('overlay .glb', l.overlay, `${stem}.overlay.glb`) : null,
      l.preview ? item('preview .png', l.preview, `${stem}.preview.png`) : null,
      l.input ? item('input', l.input, job.upload.filename || 'input') : null,
      h(
        'button.danger',
        {
          type: 'button',
          onclick: async () => {
            const what = FINAL.has(job.status) ? 'Delete this job and its files?' : 'Cancel this job?';
            if (!confirm(what)) return;
            try {
              const left = await deleteJob(l.self);
              if (left) showHead(left);
              else location.hash = '#/';
            } catch (e) {
              alert(e.message);
            }
          },
        },
        FINAL.has(job.status) ? 'Delete' : 'Cancel',
      ),
    );
  };

  const showViewer = async (job) => {
    const section = h('section.viewer-section', {}, h('h2', {}, 'Model'));
    body.append(section);
    const { Viewer, webglAvailable } = await import('./viewer.js');
    if (disposed) return;
    if (!webglAvailable()) {
      section.append(h('p.note', {}, 'This browser has no WebGL: the server\u2019s preview (input left, result right) instead.'));
      if (job.links.preview) {
        const img = h('img.preview-large#preview-image', { alt: 'preview' });
        section.append(img);
        img.src = URL.createObjectURL(await getBlob(job.links.preview));
      }
      return;
    }
    const stage = h('div.viewer#viewer', { dataset: { state: 'loading' } });
    const legend = h('ul.legend#legend');
    const modes = h('div.modes', { role: 'radiogroup', 'aria-label': 'Show' });
    const xray = h('label.check', {}, h('input#xray', { type: 'checkbox', onchange: (e) => viewer.setXray(e.target.checked) }), 'x-ray');
    section.append(h('div.viewer-tools', {}, modes, xray, h('button.secondary', { type: 'button', onclick: () => viewer.frame() }, 'Reset view')), stage, legend);
    viewer = new Viewer(stage);
    try {
      const [input, overlay] = await Promise.all([
        job.links.input ? getBytes(job.links.input) : null,
        job.links.overlay ? getBytes(job.links.overlay) : null,
      ]);
      if (disposed) return;
      if (input) viewer.setInput(input, job.upload.format);
      if (overlay) await viewer.setResult(overlay);
      const available = [input && 'input', overlay && 'result', input && overlay && 'both'].filter(Boolean);
      const initial = available.includes('both') ? 'both' : available[0];
      for (const mode of ['both', 'input', 'result']) {
        if (!available.includes(mode)) continue;
        modes.append(
          h('label.check', {}, h('input', { type: 'radio', name: 'mode', value: mode, checked: mode === initial, onchange: () => viewer.setMode(mode) }), mode === 'both' ? 'input | result' : mode),
        );
      }
      viewer.setMode(initial);
      legend.replaceChildren(
        ...viewer.kinds().map(({ kind, colour, faces }) =>
          h(
            'li',
            { dataset: { kind, faces: String(faces) } },
            h('label.check', {}, h('input', { type: 'checkbox', checked: true, onchange: (e) => viewer.setKindVisible(kind, e.target.checked) }), h('span.swatch', { style: `background:${colour}` }), `${KIND_LABELS[kind] || kind}: ${faces.toLocaleString('en')} faces`),
          ),
        ),
      );
      stage.dataset.state = 'ready';
    } catch (err) {
      stage.dataset.state = 'error';
      section.append(errorBox(err));
    }
  };

  const showBody = async (job) => {
    body.replaceChildren();
    if (!FINAL.has(job.status)) {
      body.append(h('p.note', {}, 'The model and the report appear here when the job finishes.'));
      return;
    }
    if (job.links.input || job.links.overlay) showViewer(job);
    if (job.links.report) {
      const slot = h('section.report-slot', {}, h('h2', {}, 'Report'));
      body.append(slot);
      try {
        const { data } = await getJSON(job.links.report);
        if (!disposed) slot.append(renderReport(data));
      } catch (err) {
        slot.append(errorBox(err));
      }
    }
  };

  const start = async () => {
    let job;
    try {
      ({ data: job } = await getJSON(`/v1/jobs/${id}`));
    } catch (err) {
      head.replaceChildren(errorBox(err));
      return;
    }
    if (disposed) return;
    showHead(job);
    showBody(job);
    if (FINAL.has(job.status)) return;
    stopEvents = followEvents(job.links.events || `/v1/jobs/${id}/events`, (event) => {
      if (event.type === 'job') {
        job = event.data;
        showHead(job);
        showBody(job);
        return;
      }
      if (event.type === 'status') job = { ...job, status: event.data.status };
      if (event.type === 'stage' || event.type === 'progress') {
        job = { ...job, stage: event.data.stage ?? job.stage, progress: event.data.progress ?? job.progress };
      }
      const badge = head.querySelector('.badge');
      badge?.replaceWith(statusBadge(job.status));
      const bar = head.querySelector('.progress');
      if (bar) setProgress(bar, job.progress, job.status);
      const stageEl = head.querySelector('#job-stage');
      if (stageEl) stageEl.textContent = job.stage || '';
    });
  };
  start();

  return () => {
    disposed = true;
    stopEvents?.();
    viewer?.dispose();
  };
}
