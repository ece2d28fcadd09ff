/* Compiled kernels for the two sequential passes of the clean path (bench/README.md, branch speed4).
 *
 * Plain CPython C API and the buffer protocol: the caller (kernels.py) allocates every array with numpy
 * and passes it in; nothing here knows numpy. Each kernel gives exactly the arrays of its numpy
 * counterpart, which stays the fallback when this module is not built:
 *
 *   group_rows    weld.group_identical_rows: rows grouped bit for bit, groups numbered by first
 *                 occurrence (one pass over the rows with an open-addressing table of the distinct rows)
 *   edge_sort     adjacency.edge_face_adjacency's stable sort of the undirected half-edge keys
 *   edge_collect  (lo, hi, half-edge) is a counting sort on lo then a small sort on (hi, half-edge) in each
 *                 bucket; edge_collect walks the sorted half-edges once and writes every output array
 *   one_fan_each  nonmanifold._one_fan_each on a closed, oriented mesh: each vertex's corners one cycle
 *   stl_fill      io/stl.py's records: corners gathered into them, the normals' cross products beside
 *   stl_vertices  io/stl.py's read: the records' corners copied out and bounded in one pass
 *   faces_distinct, near_collinear_soup   cleanup's duplicate-face and zero-area (float64) tests
 *   column_sums   numpy's mean over axis 0 of (n, 3) float64 (one row per step), without its per-row calls
 *
 * The loops release the GIL: the pipeline's background threads (manifold3d's check) run beside them.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#define P1 0x9E3779B97F4A7C15ULL
#define M1 0xBF58476D1CE4E5B9ULL
#define M2 0x94D049BB133111EBULL

/* A writable or read-only, C-contiguous buffer of at least `bytes` bytes. */
static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t bytes, int writable, const char *name) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    if (view->len < bytes) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes, need %zd", name, view->len, bytes);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* The buffers objs[0..count), each of at least sizes[i] bytes, the ones from first_writable on writable;
 * on failure those already taken are released and -1 returned with the error set. */
static int get_buffers(PyObject *const *objs, Py_buffer *views, const Py_ssize_t *sizes, const char *const *names,
                       int count, int first_writable) {
    for (int i = 0; i < count; i++) {
        if (get_buffer(objs[i], &views[i], sizes[i], i >= first_writable, names[i]) < 0) {
            while (i-- > 0)
                PyBuffer_Release(&views[i]);
            return -1;
        }
    }
    return 0;
}

static void release_buffers(Py_buffer *views, int count) {
    for (int i = 0; i < count; i++)
        PyBuffer_Release(&views[i]);
}

/* ---- group_rows ------------------------------------------------------------------------------------ */

static inline uint64_t hash_words(const uint32_t *w, Py_ssize_t nw) {
    uint64_t h = 0;
    Py_ssize_t j = 0;
    for (; j + 1 < nw; j += 2) {
        h ^= ((uint64_t)w[j + 1] << 32) | w[j];
        h *= P1;
        h ^= h >> 32;
    }
    if (j < nw) {
        h ^= w[j];
        h *= M1;
    }
    /* splitmix64's finalizer: every input bit reaches the low bits the table is indexed by */
    h ^= h >> 31;
    h *= M2;
    h ^= h >> 29;
    return h;
}

/* Rows ahead of the one probed whose table slot is fetched into cache (the slot's distinct row at half of it). */
#define PREFETCH_AHEAD 64

/* hash_words of the row at r as the pass compares it (float words: -0.0 as +0.0), using scratch. */
static inline uint64_t row_hash(const uint32_t *r, Py_ssize_t nw, int float_words, uint32_t *scratch) {
    if (!float_words)
        return hash_words(r, nw);
    for (Py_ssize_t j = 0; j < nw; j++)
        scratch[j] = r[j] == 0x80000000u ? 0u : r[j];
    return hash_words(scratch, nw);
}

/* Rehash the k distinct rows into a table of `cap` slots (a power of two); slot = group + 1, 0 empty. */
static uint32_t *build_table(const uint32_t *distinct, Py_ssize_t k, Py_ssize_t nw, size_t cap) {
    uint32_t *table = calloc(cap, sizeof(uint32_t));
    if (table == NULL)
        return NULL;
    size_t mask = cap - 1;
    for (Py_ssize_t g = 0; g < k; g++) {
        size_t s = hash_words(distinct + g * nw, nw) & mask;
        while (table[s])
            s = (s + 1) & mask;
        table[s] = (uint32_t)(g + 1);
    }
    return table;
}

/* The grouping pass; inlined with the row width a constant where it is the STL's 3 float32 words. */
static inline __attribute__((always_inline)) Py_ssize_t
group_pass(const uint32_t *rows, Py_ssize_t n, Py_ssize_t nw, int float_words, int64_t *inverse, int64_t *first,
           uint32_t *distinct, uint32_t **table_p, size_t cap, int *failed_p) {
    uint32_t *table = *table_p;
    uint32_t row[64];
    Py_ssize_t k = 0;
    int failed = 0;
    size_t mask = cap - 1;
    uint64_t ring[PREFETCH_AHEAD];  /* the hashes of the rows i .. i + PREFETCH_AHEAD - 1 */
    for (Py_ssize_t i = 0; i < PREFETCH_AHEAD && i < n; i++)
        ring[i] = row_hash(rows + i * nw, nw, float_words, row);
    for (Py_ssize_t i = 0; i < n && !failed; i++) {
        /* the table slot of the row PREFETCH_AHEAD on, and the distinct row held in the slot of the one
         * half as far on, fetched ahead: a probe's two dependent cache misses overlap other rows' work
         * (a hint only: what is read below is the same either way) */
        uint64_t hash = ring[i % PREFETCH_AHEAD];
        if (i + PREFETCH_AHEAD < n) {
            uint64_t later = row_hash(rows + (i + PREFETCH_AHEAD) * nw, nw, float_words, row);
            ring[i % PREFETCH_AHEAD] = later;
            __builtin_prefetch(&table[later & mask]);
        }
        if (i + PREFETCH_AHEAD / 2 < n) {
            uint32_t ahead = table[ring[(i + PREFETCH_AHEAD / 2) % PREFETCH_AHEAD] & mask];
            if (ahead)
                __builtin_prefetch(distinct + (Py_ssize_t)(ahead - 1) * nw);
        }
        const uint32_t *r = rows + i * nw;
        if (float_words) {
            for (Py_ssize_t j = 0; j < nw; j++)
                row[j] = r[j] == 0x80000000u ? 0u : r[j];
            r = row;
        }
        size_t s = hash & mask;
        uint32_t slot;
        while ((slot = table[s]) != 0) {
            if (memcmp(distinct + (Py_ssize_t)(slot - 1) * nw, r, nw * sizeof(uint32_t)) == 0)
                break;
            s = (s + 1) & mask;
        }
        if (slot) {
            inverse[i] = slot - 1;
            continue;
        }
        memcpy(distinct + k * nw, r, nw * sizeof(uint32_t));
        table[s] = (uint32_t)(k + 1);
        first[k] = i;
        inverse[i] = k;
        k++;
        if ((size_t)k * 2 > cap) {  /* keep the load under 1/2: linear probing stays short */
            cap <<= 1;
            free(table);
            table = build_table(distinct, k, nw, cap);
            failed = table == NULL;
            mask = cap - 1;
        }
    }
    *table_p = table;
    *failed_p = failed;
    return k;
}

static Py_ssize_t group_pass3(const uint32_t *rows, Py_ssize_t n, int64_t *inverse, int64_t *first,
                              uint32_t *distinct, uint32_t **table_p, size_t cap, int *failed_p) {
    return group_pass(rows, n, 3, 1, inverse, first, distinct, table_p, cap, failed_p);
}

static Py_ssize_t group_passn(const uint32_t *rows, Py_ssize_t n, Py_ssize_t nw, int float_words, int64_t *inverse,
                              int64_t *first, uint32_t *distinct, uint32_t **table_p, size_t cap,
                              int *failed_p) {
    return group_pass(rows, n, nw, float_words, inverse, first, distinct, table_p, cap, failed_p);
}

/* group_rows(rows, n, words, float_words, inverse, first) -> k
 *
 * rows: n rows of `words` uint32 words each; float_words: treat each word as a float32 and compare -0.0
 * equal to +0.0 (the word 0x80000000 counts as 0). inverse (n,) int64 and first (>= k,) int64 are
 * written: group of each row, first row of each group, groups numbered in order of first occurrence.
 * Returns -1 when n does not fit the table's 32-bit slots (the caller then groups with numpy). */
static PyObject *group_rows(PyObject *self, PyObject *args) {
    PyObject *rows_obj, *inverse_obj, *first_obj;
    Py_ssize_t n, nw;
    int float_words;
    if (!PyArg_ParseTuple(args, "OnnpOO", &rows_obj, &n, &nw, &float_words, &inverse_obj, &first_obj))
        return NULL;
    if (n < 0 || nw < 1 || nw > 64)
        return PyErr_Format(PyExc_ValueError, "group_rows: n = %zd, words = %zd", n, nw);
    if (n >= (Py_ssize_t)0x7FFFFFFF)
        return PyLong_FromLong(-1);
    PyObject *const objs[3] = {rows_obj, inverse_obj, first_obj};
    const Py_ssize_t sizes[3] = {n * nw * 4, n * 8, n * 8};
    const char *const names[3] = {"rows", "inverse", "first"};
    Py_buffer bufs[3];
    if (get_buffers(objs, bufs, sizes, names, 3, 1) < 0)
        return NULL;
    const uint32_t *rows = bufs[0].buf;
    int64_t *inverse = bufs[1].buf, *first = bufs[2].buf;
    /* the distinct rows, compact: probes compare against this small array, not the scattered input */
    uint32_t *distinct = malloc((size_t)(n > 0 ? n : 1) * nw * sizeof(uint32_t));
    size_t cap = 64;
    while (cap < (size_t)n / 2)  /* a soup has each corner ~6 times: k ~ n / 6, so load <= 1/3 at first */
        cap <<= 1;
    uint32_t *table = distinct ? calloc(cap, sizeof(uint32_t)) : NULL;
    Py_ssize_t k = 0;
    int failed = table == NULL;

    Py_BEGIN_ALLOW_THREADS
    if (!failed) {
        int pass_failed = 0;
        k = nw == 3 && float_words
                ? group_pass3(rows, n, inverse, first, distinct, &table, cap, &pass_failed)
                : group_passn(rows, n, nw, float_words, inverse, first, distinct, &table, cap, &pass_failed);
        failed = pass_failed;
    }
    Py_END_ALLOW_THREADS

    free(table);
    free(distinct);
    release_buffers(bufs, 3);
    if (failed || distinct == NULL)
        return PyErr_NoMemory();
    return PyLong_FromSsize_t(k);
}

/* ---- edge_sort / edge_collect -------------------------------------------------------------------- */

/* A sorted half-edge: (hi << 33) | (k << 1) | (its start is hi, i.e. it runs hi -> lo). Sorting the words
 * within a bucket of equal lo orders by (hi, k): the numpy path's stable sort of lo·n + hi. */
#define HALF_HI(p) ((int64_t)((p) >> 33))
#define HALF_K(p) ((int64_t)(((p) >> 1) & 0xFFFFFFFFULL))
#define HALF_DOWN(p) ((int)((p) & 1))

static int cmp_u64(const void *a, const void *b) {
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

static void sort_bucket(uint64_t *a, Py_ssize_t len) {
    if (len > 24) {  /* a vertex of high degree (a fan's centre): no quadratic insertion sort */
        qsort(a, len, sizeof(uint64_t), cmp_u64);
        return;
    }
    for (Py_ssize_t i = 1; i < len; i++) {
        uint64_t x = a[i];
        Py_ssize_t j = i;
        for (; j > 0 && a[j - 1] > x; j--)
            a[j] = a[j - 1];
        a[j] = x;
    }
}

/* edge_sort(faces, m, n, packed, ends) -> (edges, manifold edges) or None
 *
 * faces: (m, 3) int64, every index in [0, n); packed (3m,) uint64 and ends (n,) int64 are scratch the
 * caller keeps for edge_collect: the half-edges sorted, and where each vertex's bucket ends. None when an
 * index is out of range or the sizes do not fit the packed words (the caller then sorts with numpy). */
static PyObject *edge_sort(PyObject *self, PyObject *args) {
    PyObject *faces_obj, *packed_obj, *ends_obj;
    Py_ssize_t m, n;
    if (!PyArg_ParseTuple(args, "OnnOO", &faces_obj, &m, &n, &packed_obj, &ends_obj))
        return NULL;
    if (m < 0 || n < 1)
        return PyErr_Format(PyExc_ValueError, "edge_sort: m = %zd, n = %zd", m, n);
    if (3 * (uint64_t)m > 0xFFFFFFFFULL || (uint64_t)n > 0x7FFFFFFFULL)
        Py_RETURN_NONE;
    PyObject *const objs[3] = {faces_obj, packed_obj, ends_obj};
    const Py_ssize_t sizes[3] = {m * 24, m * 24, n * 8};
    const char *const names[3] = {"faces", "packed", "ends"};
    Py_buffer bufs[3];
    if (get_buffers(objs, bufs, sizes, names, 3, 1) < 0)
        return NULL;
    const int64_t *faces = bufs[0].buf;
    uint64_t *packed = bufs[1].buf;
    int64_t *ends = bufs[2].buf;
    Py_ssize_t h = 3 * m, n_edges = 0, n_two = 0;
    int bad = 0;

    Py_BEGIN_ALLOW_THREADS
    memset(ends, 0, n * sizeof(int64_t));
    for (Py_ssize_t k = 0; k < h; k++) {
        int64_t a = faces[k], b = faces[k % 3 == 2 ? k - 2 : k + 1];
        if (a < 0 || a >= n || b < 0 || b >= n) {
            bad = 1;
            break;
        }
        ends[a < b ? a : b]++;
    }
    if (!bad) {
        /* counting sort on lo, stable in k: ends[v] first holds where bucket v starts, then where it ends */
        int64_t total = 0;
        for (Py_ssize_t v = 0; v < n; v++) {
            int64_t c = ends[v];
            ends[v] = total;
            total += c;
        }
        for (Py_ssize_t k = 0; k < h; k++) {
            int64_t a = faces[k], b = faces[k % 3 == 2 ? k - 2 : k + 1];
            int64_t lo = a < b ? a : b, hi = a < b ? b : a;
            packed[ends[lo]++] = ((uint64_t)hi << 33) | ((uint64_t)k << 1) | (uint64_t)(a > b);
        }
        int64_t begin = 0;
        for (Py_ssize_t v = 0; v < n; v++) {
            int64_t end = ends[v];
            sort_bucket(packed + begin, end - begin);
            for (int64_t s = begin; s < end;) {
                int64_t t = s + 1, hi = HALF_HI(packed[s]);
                while (t < end && HALF_HI(packed[t]) == hi)
                    t++;
                n_edges++;
                n_two += t - s == 2;
                s = t;
            }
            begin = end;
        }
    }
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 3);
    if (bad)
        Py_RETURN_NONE;
    return Py_BuildValue("nn", n_edges, n_two);
}

/* edge_collect(packed, m, n, ends, edges, count, edge_index, twin, pairs, consistent)
 *
 * From edge_sort's scratch, writes EdgeAdjacency's arrays: edges (e, 2) int64, count (e,) int64,
 * edge_index (3m,) int64, twin (3m,) int64, pairs (k, 2) int64, consistent (k,) bool. */
static PyObject *edge_collect(PyObject *self, PyObject *args) {
    PyObject *objs[8];
    Py_ssize_t m, n, e, k2;
    if (!PyArg_ParseTuple(args, "OnnnnOOOOOOO", &objs[0], &m, &n, &e, &k2, &objs[1], &objs[2], &objs[3],
                          &objs[4], &objs[5], &objs[6], &objs[7]))
        return NULL;
    Py_ssize_t h = 3 * m;
    const Py_ssize_t sizes[8] = {h * 8, n * 8, e * 16, e * 8, h * 8, h * 8, k2 * 16, k2};
    const char *const names[8] = {"packed", "ends", "edges", "count", "edge_index", "twin", "pairs", "consistent"};
    Py_buffer bufs[8];
    if (get_buffers(objs, bufs, sizes, names, 8, 2) < 0)
        return NULL;
    const uint64_t *packed = bufs[0].buf;
    const int64_t *ends = bufs[1].buf;
    int64_t *edges = bufs[2].buf, *count = bufs[3].buf, *edge_index = bufs[4].buf, *twin = bufs[5].buf, *pairs = bufs[6].buf;
    char *consistent = bufs[7].buf;
    Py_ssize_t written = 0, written_two = 0;

    Py_BEGIN_ALLOW_THREADS
    int64_t begin = 0, eid = 0, p = 0;
    for (Py_ssize_t v = 0; v < n && eid < e; v++) {
        int64_t end = ends[v];
        for (int64_t s = begin; s < end;) {
            int64_t t = s + 1, hi = HALF_HI(packed[s]);
            while (t < end && HALF_HI(packed[t]) == hi)
                t++;
            if (eid == e)
                break;
            edges[2 * eid] = v;
            edges[2 * eid + 1] = hi;
            count[eid] = t - s;
            for (int64_t q = s; q < t; q++) {
                edge_index[HALF_K(packed[q])] = eid;
                twin[HALF_K(packed[q])] = -1;
            }
            if (t - s == 2 && p < k2) {
                int64_t a = HALF_K(packed[s]), c = HALF_K(packed[s + 1]);
                pairs[2 * p] = a;
                pairs[2 * p + 1] = c;
                twin[a] = c;
                twin[c] = a;
                consistent[p] = HALF_DOWN(packed[s]) != HALF_DOWN(packed[s + 1]);
                p++;
            }
            eid++;
            s = t;
        }
        begin = end;
    }
    written = eid;
    written_two = p;
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 8);
    if (written != e || written_two != k2)
        return PyErr_Format(PyExc_ValueError, "edge_collect: %zd edges, %zd pairs, expected %zd, %zd",
                            written, written_two, e, k2);
    Py_RETURN_NONE;
}

/* ---- connected_labels ---------------------------------------------------------------------------- */

static inline int64_t find_root(int64_t *parent, int64_t x) {
    while (parent[x] != x) {
        parent[x] = parent[parent[x]];  /* path halving */
        x = parent[x];
    }
    return x;
}

/* connected_labels(lo, hi, e, n, labels) -> c, or -1 when an end is outside [0, n)
 *
 * Union-find, the larger root hooked under the smaller, so each root is its component's smallest node;
 * then components numbered in order of their smallest node (components.connected_labels' numbering).
 * labels (n,) int64 holds the parents, then the component of each node. */
static PyObject *connected_labels(PyObject *self, PyObject *args) {
    PyObject *lo_obj, *hi_obj, *labels_obj;
    Py_ssize_t e, n;
    if (!PyArg_ParseTuple(args, "OOnnO", &lo_obj, &hi_obj, &e, &n, &labels_obj))
        return NULL;
    if (e < 0 || n < 0)
        return PyErr_Format(PyExc_ValueError, "connected_labels: e = %zd, n = %zd", e, n);
    PyObject *const objs[3] = {lo_obj, hi_obj, labels_obj};
    const Py_ssize_t sizes[3] = {e * 8, e * 8, n * 8};
    const char *const names[3] = {"lo", "hi", "labels"};
    Py_buffer bufs[3];
    if (get_buffers(objs, bufs, sizes, names, 3, 2) < 0)
        return NULL;
    const int64_t *lo = bufs[0].buf, *hi = bufs[1].buf;
    int64_t *parent = bufs[2].buf;
    Py_ssize_t c = 0;

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t v = 0; v < n; v++)
        parent[v] = v;
    for (Py_ssize_t i = 0; i < e; i++) {
        int64_t a = lo[i], b = hi[i];
        if (a < 0 || a >= n || b < 0 || b >= n) {
            c = -1;
            break;
        }
        a = find_root(parent, a);
        b = find_root(parent, b);
        if (a < b)
            parent[b] = a;
        else if (b < a)
            parent[a] = b;
    }
    if (c == 0) {
        /* parent[v] <= v throughout: in increasing order each node's parent already points at its root */
        for (Py_ssize_t v = 0; v < n; v++)
            parent[v] = parent[parent[v]];
        /* and each root (its component's smallest node) is numbered before the nodes under it */
        for (Py_ssize_t v = 0; v < n; v++)
            parent[v] = parent[v] == v ? c++ : parent[parent[v]];
    }
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 3);
    return PyLong_FromSsize_t(c);
}

/* ---- one_fan_each ---------------------------------------------------------------------------- */

/* one_fan_each(corner_vertex, twin, m, n, max_walk) -> 1, 0, or -1
 *
 * A closed, consistently oriented mesh: twin (3m,) int64 the other half-edge of every half-edge, which
 * runs the other way. The corner after corner c around its vertex is next(twin[c]) (where that twin
 * ends); 1 when those cycles are one per vertex (every vertex a single fan), 0 when some vertex has two
 * fans or more than max_walk corners (nonmanifold._one_fan_each's answer), -1 when the input is not such
 * a mesh (an index out of range, a corner sent to another vertex: the caller then runs the numpy path). */
static PyObject *one_fan_each(PyObject *self, PyObject *args) {
    PyObject *cv_obj, *twin_obj;
    Py_ssize_t m, n, max_walk;
    if (!PyArg_ParseTuple(args, "OOnnn", &cv_obj, &twin_obj, &m, &n, &max_walk))
        return NULL;
    if (m < 0 || n < 0)
        return PyErr_Format(PyExc_ValueError, "one_fan_each: m = %zd, n = %zd", m, n);
    PyObject *const objs[2] = {cv_obj, twin_obj};
    const Py_ssize_t sizes[2] = {3 * m * 8, 3 * m * 8};
    const char *const names[2] = {"corner_vertex", "twin"};
    Py_buffer bufs[2];
    if (get_buffers(objs, bufs, sizes, names, 2, 2) < 0)
        return NULL;
    const int64_t *cv = bufs[0].buf, *twin = bufs[1].buf;
    Py_ssize_t h = 3 * m;
    unsigned char *seen = calloc((size_t)(h > 0 ? h : 1), 1);  /* corners walked */
    int64_t *valence = calloc((size_t)(n > 0 ? n : 1), sizeof(int64_t));
    int result = seen && valence ? 1 : -2;

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t c = 0; c < h && result == 1; c++) {
        if (cv[c] < 0 || cv[c] >= n)
            result = -1;
        else
            valence[cv[c]]++;
    }
    for (Py_ssize_t v = 0; v < n && result == 1; v++)
        if (valence[v] > max_walk && valence[v] > 1)
            result = 0;
    for (Py_ssize_t c = 0; c < h && result == 1; c++) {
        if (seen[c])
            continue;
        /* a new cycle: it must hold every corner of its vertex */
        int64_t v = cv[c], length = 0, at = c;
        do {
            seen[at] = 1;
            length++;
            int64_t t = twin[at];
            if (t < 0 || t >= h) {
                result = -1;
                break;
            }
            at = t % 3 == 2 ? t - 2 : t + 1;
            if (cv[at] != v) {
                result = -1;
                break;
            }
        } while (at != c && length <= valence[v]);
        if (result == 1 && length != valence[v])
            result = length < valence[v] ? 0 : -1;
    }
    Py_END_ALLOW_THREADS

    free(seen);
    free(valence);
    release_buffers(bufs, 2);
    if (result == -2)
        return PyErr_NoMemory();
    return PyLong_FromLong(result);
}

/* ---- stl_fill ------------------------------------------------------------------------------------ */

/* stl_fill(v32, nv, faces, records, start, stop, cross) -> None
 *
 * Binary STL records start..stop of faces (m, 3) int64 on v32 (nv, 3) float32: each record's three corners
 * and a zero attribute written (the 50-byte records: normal 12, corners 36, attribute 2), and each face's
 * cross product (b - a) x (c - a) of its corners widened to float64 into cross (stop - start, 3) float64,
 * every product and difference rounded on its own (built with -ffp-contract=off) as numpy's are. The
 * caller scales it to unit length with numpy and writes the normals. ValueError for an index outside v32. */
static PyObject *stl_fill(PyObject *self, PyObject *args) {
    PyObject *v_obj, *faces_obj, *rec_obj, *cross_obj;
    Py_ssize_t nv, start, stop;
    if (!PyArg_ParseTuple(args, "OnOOnnO", &v_obj, &nv, &faces_obj, &rec_obj, &start, &stop, &cross_obj))
        return NULL;
    if (nv < 0 || start < 0 || stop < start)
        return PyErr_Format(PyExc_ValueError, "stl_fill: nv = %zd, start = %zd, stop = %zd", nv, start, stop);
    PyObject *const objs[4] = {v_obj, faces_obj, rec_obj, cross_obj};
    const Py_ssize_t sizes[4] = {nv * 12, stop * 24, stop * 50, (stop - start) * 24};
    const char *const names[4] = {"v32", "faces", "records", "cross"};
    Py_buffer bufs[4];
    if (get_buffers(objs, bufs, sizes, names, 4, 2) < 0)
        return NULL;
    const float *v = bufs[0].buf;
    const int64_t *faces = bufs[1].buf;
    unsigned char *rec = bufs[2].buf;
    double *cross = bufs[3].buf;
    int bad = 0;

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = start; i < stop; i++) {
        const int64_t *f = faces + 3 * i;
        if (f[0] < 0 || f[0] >= nv || f[1] < 0 || f[1] >= nv || f[2] < 0 || f[2] >= nv) {
            bad = 1;
            break;
        }
        const float *a = v + 3 * f[0], *b = v + 3 * f[1], *c = v + 3 * f[2];
        unsigned char *r = rec + 50 * i;
        memcpy(r + 12, a, 12);
        memcpy(r + 24, b, 12);
        memcpy(r + 36, c, 12);
        r[48] = r[49] = 0;
        double u0 = (double)b[0] - (double)a[0], u1 = (double)b[1] - (double)a[1], u2 = (double)b[2] - (double)a[2];
        double w0 = (double)c[0] - (double)a[0], w1 = (double)c[1] - (double)a[1], w2 = (double)c[2] - (double)a[2];
        double *n = cross + 3 * (i - start);
        n[0] = u1 * w2 - u2 * w1;
        n[1] = u2 * w0 - u0 * w2;
        n[2] = u0 * w1 - u1 * w0;
    }
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 4);
    if (bad)
        return PyErr_Format(PyExc_ValueError, "stl_fill: a face index outside 0..%zd", nv - 1);
    Py_RETURN_NONE;
}

static inline uint64_t face_key(const int64_t *t, int bits) {
    uint64_t a = (uint64_t)t[0], b = (uint64_t)t[1], c = (uint64_t)t[2];
    uint64_t lo = a < b ? a : b, hi = a < b ? b : a;
    uint64_t low = lo < c ? lo : c, high = hi > c ? hi : c;
    uint64_t mid = a + b + c - low - high;
    return (low << (2 * bits)) | (mid << bits) | high;
}

static inline uint64_t key_slot(uint64_t key) {
    key ^= key >> 31;
    key *= M2;
    key ^= key >> 29;
    return key;
}

/* ---- faces_distinct ----------------------------------------------------------------------------- */

/* faces_distinct(faces, m) -> 1 when no two faces of faces (m, 3) int64 are on the same three vertices,
 * 0 when two are, -1 when not decided here (a negative index, or indices too large for the three to pack
 * in one word: cleanup's numpy test then runs). Each face's sorted indices packed in one word go into an
 * open-addressing set (cleanup._first_with_same_vertices' key); the slot of the face 32 on is prefetched. */
static PyObject *faces_distinct(PyObject *self, PyObject *args) {
    PyObject *faces_obj;
    Py_ssize_t m;
    if (!PyArg_ParseTuple(args, "On", &faces_obj, &m))
        return NULL;
    if (m < 0)
        return PyErr_Format(PyExc_ValueError, "faces_distinct: m = %zd", m);
    Py_buffer buf;
    if (get_buffer(faces_obj, &buf, m * 24, 0, "faces") < 0)
        return NULL;
    const int64_t *f = buf.buf;
    int result = 1;
    uint64_t *table = NULL;
    size_t cap = 64;
    while (cap < (size_t)m + (size_t)m / 2)
        cap <<= 1;

    Py_BEGIN_ALLOW_THREADS
    int64_t top = 0;
    for (Py_ssize_t k = 0; k < 3 * m; k++) {
        if (f[k] < 0) {
            result = -1;
            break;
        }
        top = f[k] > top ? f[k] : top;
    }
    int bits = 1;
    while (bits < 63 && (top >> bits) != 0)
        bits++;
    if (result == 1 && 3 * bits > 63)
        result = -1;
    if (result == 1) {
        table = calloc(cap, sizeof(uint64_t));
        if (table == NULL)
            result = -2;
    }
    if (result == 1) {
        size_t mask = cap - 1;
#define FACE_KEY(i) (face_key(f + 3 * (i), bits))
        for (Py_ssize_t i = 0; i < m; i++) {
            if (i + 64 < m)
                __builtin_prefetch(&table[key_slot(FACE_KEY(i + 64)) & mask]);
            uint64_t key = FACE_KEY(i) + 1;  /* 0 marks an empty slot */
            size_t s = key_slot(key - 1) & mask;
            while (table[s] != 0 && table[s] != key)
                s = (s + 1) & mask;
            if (table[s] == key) {
                result = 0;
                break;
            }
            table[s] = key;
        }
#undef FACE_KEY
    }
    Py_END_ALLOW_THREADS

    free(table);
    PyBuffer_Release(&buf);
    if (result == -2)
        return PyErr_NoMemory();
    return PyLong_FromLong(result);
}

/* ---- stl_vertices ------------------------------------------------------------------------------- */

/* stl_vertices(data, offset, count, vertices) -> (xmin, ymin, zmin, xmax, ymax, zmax) or None
 *
 * The corners of count binary STL records starting at byte offset of data copied into vertices
 * (3 count, 3) float32, and their bounds per column, returned only where they are numpy's bits for sure:
 * every coordinate finite and no bound a zero (whose sign numpy's reduction order decides); None
 * otherwise (the caller then takes the bounds with numpy; the copy is made either way). */
static PyObject *stl_vertices(PyObject *self, PyObject *args) {
    PyObject *data_obj, *out_obj;
    Py_ssize_t offset, count;
    if (!PyArg_ParseTuple(args, "OnnO", &data_obj, &offset, &count, &out_obj))
        return NULL;
    if (offset < 0 || count < 0)
        return PyErr_Format(PyExc_ValueError, "stl_vertices: offset = %zd, count = %zd", offset, count);
    PyObject *const objs[2] = {data_obj, out_obj};
    const Py_ssize_t sizes[2] = {offset + 50 * count, 36 * count};
    const char *const names[2] = {"data", "vertices"};
    Py_buffer bufs[2];
    if (get_buffers(objs, bufs, sizes, names, 2, 1) < 0)
        return NULL;
    const unsigned char *rec = (const unsigned char *)bufs[0].buf + offset;
    float *out = bufs[1].buf;
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    int finite = 1;

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < count; i++) {
        float *o = out + 9 * i;
        memcpy(o, rec + 50 * i + 12, 36);
        for (int k = 0; k < 9; k++) {
            float x = o[k];
            int j = k % 3;
            finite &= isfinite(x) != 0;
            lo[j] = x < lo[j] ? x : lo[j];
            hi[j] = x > hi[j] ? x : hi[j];
        }
    }
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 2);
    if (!finite || count == 0)
        Py_RETURN_NONE;
    for (int j = 0; j < 3; j++)
        if (lo[j] == 0.0f || hi[j] == 0.0f)
            Py_RETURN_NONE;
    return Py_BuildValue("dddddd", (double)lo[0], (double)lo[1], (double)lo[2], (double)hi[0], (double)hi[1],
                         (double)hi[2]);
}

/* ---- near_collinear_soup ------------------------------------------------------------------------ */

/* near_collinear_soup(corners, m, bound, near) -> None
 *
 * cleanup._near_collinear of a plain float32 soup (face i = corners 3i, 3i + 1, 3i + 2 of (3m, 3) float32):
 * near (m,) bool set where the float64 cross product (b - a) x (c - a) is within bound (relative) of 0 in
 * every component, |p - q| <= (|p| + |q|) bound, each operation rounded on its own as numpy's are. */
static PyObject *near_collinear_soup(PyObject *self, PyObject *args) {
    PyObject *corners_obj, *near_obj;
    Py_ssize_t m;
    double bound;
    if (!PyArg_ParseTuple(args, "OndO", &corners_obj, &m, &bound, &near_obj))
        return NULL;
    if (m < 0)
        return PyErr_Format(PyExc_ValueError, "near_collinear_soup: m = %zd", m);
    PyObject *const objs[2] = {corners_obj, near_obj};
    const Py_ssize_t sizes[2] = {36 * m, m};
    const char *const names[2] = {"corners", "near"};
    Py_buffer bufs[2];
    if (get_buffers(objs, bufs, sizes, names, 2, 1) < 0)
        return NULL;
    const float *c = bufs[0].buf;
    char *near = bufs[1].buf;

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < m; i++) {
        const float *t = c + 9 * i;
        double d1[3], d2[3];
        for (int j = 0; j < 3; j++) {
            d1[j] = (double)t[3 + j] - (double)t[j];
            d2[j] = (double)t[6 + j] - (double)t[j];
        }
        int ok = 1;
        static const int pick[3][2] = {{1, 2}, {2, 0}, {0, 1}};
        for (int r = 0; r < 3; r++) {
            int a = pick[r][0], b = pick[r][1];
            double p = d1[a] * d2[b], q = d1[b] * d2[a];
            double gap = fabs(p - q);
            double limit = (fabs(p) + fabs(q)) * bound;
            ok &= gap <= limit;
        }
        near[i] = (char)ok;
    }
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 2);
    Py_RETURN_NONE;
}

/* ---- column_sums ---------------------------------------------------------------------------------- */

/* column_sums(rows, n, c, sums) -> None: sums (c,) float64 = each column of rows (n, c) float64 added up row
 * after row from 0.0, the order numpy's sum over axis 0 of a C-contiguous array takes (one row per step). */
static PyObject *column_sums(PyObject *self, PyObject *args) {
    PyObject *rows_obj, *sums_obj;
    Py_ssize_t n, c;
    if (!PyArg_ParseTuple(args, "OnnO", &rows_obj, &n, &c, &sums_obj))
        return NULL;
    if (n < 0 || c < 1 || c > 16)
        return PyErr_Format(PyExc_ValueError, "column_sums: n = %zd, c = %zd", n, c);
    PyObject *const objs[2] = {rows_obj, sums_obj};
    const Py_ssize_t sizes[2] = {n * c * 8, c * 8};
    const char *const names[2] = {"rows", "sums"};
    Py_buffer bufs[2];
    if (get_buffers(objs, bufs, sizes, names, 2, 1) < 0)
        return NULL;
    const double *rows = bufs[0].buf;
    double *sums = bufs[1].buf, acc[16];

    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t j = 0; j < c; j++)
        acc[j] = 0.0;
    for (Py_ssize_t i = 0; i < n; i++)
        for (Py_ssize_t j = 0; j < c; j++)
            acc[j] += rows[i * c + j];
    for (Py_ssize_t j = 0; j < c; j++)
        sums[j] = acc[j];
    Py_END_ALLOW_THREADS

    release_buffers(bufs, 2);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"group_rows", group_rows, METH_VARARGS, "Group bit-identical rows by first occurrence (weld)."},
    {"edge_sort", edge_sort, METH_VARARGS, "Sort the half-edges by undirected edge (edge adjacency)."},
    {"edge_collect", edge_collect, METH_VARARGS, "The edge adjacency's arrays from edge_sort's order."},
    {"connected_labels", connected_labels, METH_VARARGS, "Connected components numbered by smallest node."},
    {"one_fan_each", one_fan_each, METH_VARARGS, "Whether every vertex of a closed oriented mesh has one fan."},
    {"stl_fill", stl_fill, METH_VARARGS, "Binary STL records' corners and the faces' cross products."},
    {"faces_distinct", faces_distinct, METH_VARARGS, "Whether no two faces are on the same three vertices."},
    {"stl_vertices", stl_vertices, METH_VARARGS, "Binary STL records' corners copied out, with their bounds."},
    {"near_collinear_soup", near_collinear_soup, METH_VARARGS, "Faces of a soup near the collinearity test's bound."},
    {"column_sums", column_sums, METH_VARARGS, "Each column of a float64 array summed row after row."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
