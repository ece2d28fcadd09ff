// The repair report (GET /v1/jobs/{id}/report, RepairReport in openapi.yaml) as tables.
import { h, num, seconds, vec } from './util.js';

function table(id, columns, rows, { empty = 'none', caption } = {}) {
  const body = rows.length
    ? rows.map((r) => h('tr', { dataset: r.dataset || {} }, r.cells.map((c) => h('td', {}, c))))
    : [h('tr.empty', {}, h('td', { colSpan: columns.length }, empty))];
  return h(
    `table.report#table-${id}`,
    {},
    caption ? h('caption', {}, caption) : null,
    h('thead', {}, h('tr', {}, columns.map((c) => h('th', {}, c)))),
    h('tbody', {}, body),
  );
}

function keyValues(id, entries) {
  return h(
    `table.report.kv#table-${id}`,
    {},
    h('tbody', {}, entries.filter(([, v]) => v !== undefined).map(([k, v]) => h('tr', { dataset: { key: k } }, h('th', {}, k), h('td', {}, v)))),
  );
}

function section(title, id, ...content) {
  return h('section.report-section', { id: `report-${id}` }, h('h3', {}, title), ...content);
}

const yes = (b) => (b ? h('span.ok', {}, 'yes') : h('span.bad', {}, 'no'));

const VERIFY_ROWS = [
  ['manifold3d', (v) => v.manifold3d_status.replaceAll('_', ' ')],
  ['watertight', (v) => yes(v.watertight)],
  ['consistent winding', (v) => yes(v.winding_consistent)],
  ['outward', (v) => yes(v.outward)],
  ['volume', (v) => num(v.volume)],
  ['surface area', (v) => num(v.surface_area)],
  ['genus', (v) => num(v.genus)],
  ['shells', (v) => num(v.shells)],
  ['boundary edges', (v) => num(v.boundary_edges)],
  ['non-manifold edges', (v) => num(v.nonmanifold_edges)],
  ['why not', (v) => v.reasons.join('; ') || '—'],
];

export function renderReport(report) {
  const verify = [report.input_verification, report.verification].filter(Boolean);
  const heads = report.input_verification ? ['', 'input', report.status === 'analyzed' ? 'analyzed' : 'result'] : ['', 'result'];
  const verification = table(
    'verification',
    heads,
    VERIFY_ROWS.map(([label, get]) => ({ dataset: { key: label }, cells: [h('strong', {}, label), ...verify.map((v) => get(v))] })),
  );

  const matches = table(
    'matches',
    ['#', 'borders', 'components', 'kind', 'points', 'length', 'mean gap', 'max gap', 'score', 'accepted', 'triangles', 'where'],
    report.matches.map((m) => ({
      dataset: { id: String(m.id), accepted: String(m.accepted) },
      cells: [
        m.id,
        `${m.border_a} ↔ ${m.border_b}`,
        `${m.component_a} ↔ ${m.component_b}`,
        m.kind,
        num(m.points),
        num(m.length),
        num(m.mean_gap),
        num(m.max_gap),
        num(m.score),
        m.accepted ? h('span.ok', {}, 'yes') : h('span.bad', { title: m.reason || '' }, `no${m.reason ? `: ${m.reason}` : ''}`),
        num(m.triangles_added),
        m.centroid ? h('span', { title: `${vec(m.bbox_min)} – ${vec(m.bbox_max)}` }, vec(m.centroid)) : '—',
      ],
    })),
    { empty: 'no candidate matches (no cracks between borders)' },
  );

  const holes = table(
    'holes',
    ['#', 'vertices', 'perimeter', 'fill area', 'triangles', 'vertices added', 'method', 'centroid', 'bounding box'],
    report.holes.map((o) => ({
      dataset: { id: String(o.id) },
      cells: [o.id, num(o.vertices), num(o.perimeter), num(o.fill_area), num(o.triangles_added), num(o.vertices_added),
        h('span', { title: o.note || '' }, o.method.replaceAll('_', ' ')), vec(o.centroid), `${vec(o.bbox_min)} – ${vec(o.bbox_max)}`],
    })),
    { empty: 'no holes' },
  );

  const removed = table(
    'removed',
    ['what', 'count', 'why'],
    report.removed.map((r) => ({ dataset: { kind: r.kind }, cells: [r.kind.replaceAll('_', ' '), num(r.count), r.reason] })),
    { empty: 'nothing removed or moved' },
  );

  const s = report.selection;
  const selection = keyValues('selection', [
    ['consistent', yes(s.consistent)],
    ['method', s.method.replace('_', '-')],
    ['components flipped', s.components_flipped.length ? s.components_flipped.join(', ') : 'none'],
    ['faces flipped (selection)', num(s.faces_flipped)],
    ['faces flipped (consistency)', num(report.topology.faces_flipped_for_consistency)],
    ['artificial matches', num(s.artificial_matches)],
    ['rejected as inconsistent', num(s.rejected_inconsistent)],
  ]);

  const i = report.input;
  const t = report.topology;
  const c = report.cleanup;
  const input = keyValues('input', [
    ['format', i.format],
    ['triangles read', num(i.triangles_read)],
    ['bounding box', `${vec(i.bbox_min)} – ${vec(i.bbox_max)} ${i.units_assumed}`],
    ['vertices welded', num(c.vertices_welded)],
    ['degenerate / duplicate faces', `${num(c.degenerate_repeated_index + c.degenerate_zero_area)} / ${num(c.duplicate_faces)}`],
    ['components', num(t.components)],
    ['borders (points)', `${num(t.borders)} (${num(t.border_points)})`],
    ['non-manifold edges / vertices', `${num(t.nonmanifold_edges)} / ${num(t.nonmanifold_vertices)}`],
    ['ε', report.epsilon ? `${num(report.epsilon.value)} (${report.epsilon.method})` : '—'],
  ]);

  const parameters = table(
    'parameters',
    ['parameter', 'value', 'source', 'note'],
    Object.entries(report.parameters).map(([name, p]) => ({
      dataset: { key: name },
      cells: [name, Array.isArray(p.value) ? p.value.map((x) => num(x)).join(', ') : num(p.value), p.source, p.note || ''],
    })),
  );

  const x = report.intersections;
  const intersections = keyValues('intersections', [
    ['status', x.status.replace('_', ' ')],
    ['note', x.note || undefined],
    ['pairs intersecting', x.status === 'not_run' ? undefined : num(x.pairs_intersecting)],
    ['faces cut', x.status === 'not_run' ? undefined : num(x.faces_cut)],
    ['interior faces removed', x.status === 'not_run' ? undefined : num(x.faces_removed_interior)],
  ]);

  const timings = table(
    'timings',
    ['stage', 'time'],
    Object.entries(report.timings).map(([k, v]) => ({ dataset: { key: k }, cells: [k, seconds(v)] })),
  );

  return h(
    'div.report',
    {},
    report.reason ? h('p.reason', {}, h('strong', {}, `${report.status}: `), report.reason) : null,
    report.warnings.length ? h('ul.warnings', {}, report.warnings.map((w) => h('li', {}, w))) : null,
    section('Verification', 'verification', verification),
    section(`Matches (${report.matches.filter((m) => m.accepted).length} accepted of ${report.matches.length})`, 'matches', matches),
    section(`Holes (${report.holes.length})`, 'holes', holes),
    section('Removed', 'removed', removed),
    h('div.report-columns', {}, section('Selection and flips', 'selection', selection), section('Input', 'input', input)),
    h('div.report-columns', {}, section('Intersections', 'intersections', intersections), section('Timings', 'timings', timings)),
    section('Parameters', 'parameters', parameters),
  );
}
