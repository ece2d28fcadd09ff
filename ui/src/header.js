// The header's totals per status: links that filter the list.
import { h, STATUSES } from './util.js';

export function showTotals(totals, active) {
  const nav = document.getElementById('totals');
  nav.replaceChildren(
    ...STATUSES.map((s) =>
      h(
        `a.total.status-${s}${active === s ? '.active' : ''}`,
        { href: active === s ? '#/' : `#/?status=${s}`, dataset: { status: s }, title: `${s} jobs` },
        h('span.count', {}, String(totals?.[s] ?? 0)),
        ' ',
        s,
      ),
    ),
  );
}
