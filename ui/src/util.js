// Small DOM and formatting helpers.

/** h('div.cls#id', { attr }, ...children): an element; strings become text nodes. */
export function h(tag, attrs = {}, ...children) {
  const [, name, rest = ''] = /^([a-z0-9-]+)(.*)$/i.exec(tag);
  const el = document.createElement(name);
  for (const part of rest.match(/[.#][^.#]+/g) || []) {
    if (part[0] === '.') el.classList.add(part.slice(1));
    else el.id = part.slice(1);
  }
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value == null || value === false) continue;
    if (key.startsWith('on')) el.addEventListener(key.slice(2).toLowerCase(), value);
    else if (key === 'dataset') Object.assign(el.dataset, value);
    else if (key in el && typeof value !== 'string') el[key] = value;
    else el.setAttribute(key, value === true ? '' : value);
  }
  for (const child of children.flat(Infinity)) {
    if (child == null || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

export const STATUSES = ['queued', 'running', 'succeeded', 'failed', 'canceled'];
export const FINAL = new Set(['succeeded', 'failed', 'canceled']);

export function statusBadge(status) {
  return h(`span.badge.status-${status}`, { dataset: { status } }, status);
}

export function progressBar(progress, status) {
  const pct = Math.round((status === 'succeeded' ? 1 : progress || 0) * 100);
  return h(
    'div.progress',
    { role: 'progressbar', 'aria-valuemin': '0', 'aria-valuemax': '100', 'aria-valuenow': String(pct) },
    h(`div.bar.status-${status}`, { style: `width:${pct}%` }),
  );
}

export function setProgress(el, progress, status) {
  const pct = Math.round((status === 'succeeded' ? 1 : progress || 0) * 100);
  el.setAttribute('aria-valuenow', String(pct));
  const bar = el.querySelector('.bar');
  bar.style.width = `${pct}%`;
  bar.className = `bar status-${status}`;
}

export function bytes(n) {
  if (n == null) return '';
  const units = ['B', 'KiB', 'MiB', 'GiB'];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) {
    n /= 1024;
    i += 1;
  }
  return `${n.toFixed(i && n < 10 ? 1 : 0)} ${units[i]}`;
}

export function num(x, digits = 3) {
  if (x == null) return '—';
  if (typeof x === 'boolean') return x ? 'yes' : 'no';
  if (typeof x !== 'number') return String(x);
  if (Number.isInteger(x)) return x.toLocaleString('en');
  const a = Math.abs(x);
  if (a !== 0 && (a < 1e-3 || a >= 1e6)) return x.toExponential(2);
  return x.toLocaleString('en', { maximumSignificantDigits: digits + 1 });
}

export function vec(v) {
  return v ? `(${v.map((x) => num(x, 3)).join(', ')})` : '—';
}

export function seconds(s) {
  if (s == null) return '—';
  return s < 1 ? `${Math.round(s * 1000)} ms` : `${s.toFixed(s < 10 ? 2 : 1)} s`;
}

export function when(iso) {
  if (!iso) return '—';
  const d = new Date(iso);
  const ago = (Date.now() - d.getTime()) / 1000;
  if (ago < 60) return `${Math.max(0, Math.round(ago))} s ago`;
  if (ago < 3600) return `${Math.round(ago / 60)} min ago`;
  if (ago < 86400) return `${Math.round(ago / 3600)} h ago`;
  return d.toLocaleString();
}

export function errorBox(err) {
  return h('div.error', { role: 'alert' }, err.code ? h('code', {}, err.code) : null, ' ', err.message || String(err));
}
