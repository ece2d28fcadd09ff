// Upload by drag and drop (or a file picker), with the job options of POST /v1/jobs.
import { submitJob } from './api.js';
import { errorBox, h } from './util.js';

const FORMATS = ['stl', '3mf', 'obj', 'ply'];
const ACCEPT = '.stl,.3mf,.obj,.ply,.off,model/stl,model/3mf,model/obj';

export function renderUpload(container, { onSubmitted }) {
  const input = h('input#file-input', { type: 'file', multiple: true, accept: ACCEPT, hidden: true });
  const log = h('ul.uploads', { 'aria-live': 'polite' });

  const field = (label, control, hint) => h('label.field', {}, h('span', {}, label), control, hint ? h('small', {}, hint) : null);
  const mode = h('select', { name: 'mode' }, h('option', { value: 'repair' }, 'repair'), h('option', { value: 'analyze' }, 'analyze (detection only)'));
  const formats = FORMATS.map((f) => h('label.check', {}, h('input', { type: 'checkbox', name: 'format', value: f }), f));
  const number = (name, attrs = {}) => h('input', { type: 'number', name, step: 'any', min: '0', placeholder: 'default', ...attrs });
  const fillHoles = h('select', { name: 'fill_holes' }, h('option', { value: '' }, 'default (yes)'), h('option', { value: 'true' }, 'yes'), h('option', { value: 'false' }, 'no'));
  const options = h(
    'details.options',
    {},
    h('summary', {}, 'Options'),
    h(
      'div.option-grid',
      {},
      field('Mode', mode),
      h('div.field', {}, h('span', {}, 'Result formats'), h('div.checks', {}, formats), h('small', {}, 'none ticked: the server default')),
      field('ε (mm)', number('epsilon'), 'voting threshold; default: estimated'),
      field('Discretization (mm)', number('discretization'), 'border step; default 0.1'),
      field('Fill holes', fillHoles),
      field('Max mismatches', number('max_mismatches', { step: '1' })),
      field('Min votes', number('min_votes', { step: '1', min: '1' })),
      field('Min score', number('min_score')),
    ),
  );

  const collect = () => {
    const opts = { mode: mode.value };
    const chosen = formats.map((l) => l.querySelector('input')).filter((i) => i.checked).map((i) => i.value);
    if (chosen.length && mode.value === 'repair') opts.format = chosen;
    for (const el of options.querySelectorAll('input[type=number]')) if (el.value !== '') opts[el.name] = el.value;
    if (fillHoles.value) opts.fill_holes = fillHoles.value;
    return opts;
  };

  const send = async (files) => {
    for (const file of files) {
      const bar = h('progress', { max: 1, value: 0 });
      const item = h('li', {}, h('span.name', {}, file.name), bar);
      log.prepend(item);
      try {
        const job = await submitJob(file, collect(), (f) => (bar.value = f));
        item.remove();
        onSubmitted(job);
      } catch (err) {
        bar.remove();
        item.append(errorBox(err));
        setTimeout(() => item.remove(), 15_000);
      }
    }
  };

  const zone = h(
    'div.dropzone#dropzone',
    { tabindex: '0', role: 'button', 'aria-label': 'Upload meshes: drop files here or press to choose' },
    h('strong', {}, 'Drop STL, 3MF or OBJ files here'),
    h('span', {}, ' or '),
    h('button.linkish', { type: 'button', onclick: () => input.click() }, 'choose files'),
  );
  zone.addEventListener('keydown', (e) => (e.key === 'Enter' || e.key === ' ') && e.target === zone && input.click());
  for (const type of ['dragenter', 'dragover']) {
    zone.addEventListener(type, (e) => {
      e.preventDefault();
      zone.classList.add('over');
    });
  }
  zone.addEventListener('dragleave', () => zone.classList.remove('over'));
  zone.addEventListener('drop', (e) => {
    e.preventDefault();
    zone.classList.remove('over');
    const files = [...(e.dataTransfer?.files || [])];
    if (files.length) send(files);
  });
  input.addEventListener('change', () => {
    send([...input.files]);
    input.value = '';
  });

  container.append(h('section.upload', {}, zone, input, options, log));
}
