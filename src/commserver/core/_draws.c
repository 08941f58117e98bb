/* commserver.core._draws: draws.Keyed in C, the same numbers bit for bit.
 *
 * Every draw of the radio model is keyed BLAKE2b with an 8-byte digest, the digest read
 * big-endian as an integer and scaled by 2**-64 (draws.py documents the keys).  CPython's
 * hashlib compresses the padded key block again at every digest; here the state after
 * the key block is computed once per seed, so a draw of up to 128 bytes costs one
 * compression, and the key bytes are formatted in C.
 *
 * BLAKE2b as RFC 7693 specifies it (section 3: G, the compression F, the IV and SIGMA;
 * Appendix C's reference implementation has the same structure).  The tests check every
 * number against hashlib's BLAKE2b and against the pure-Python Keyed.
 *
 * Inputs of other types than the hot path passes (str names, int sequence numbers in
 * int64 range, a list or tuple of receivers, bytes data) are handed to the pure-Python
 * Keyed of the same key: the same numbers, and the same errors, by construction.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <string.h>

/* ---- BLAKE2b (RFC 7693) ------------------------------------------------------------ */

#define BLOCK 128
#define MAX_KEY 64
#define DIGEST 8

static const uint64_t IV[8] = {
    0x6A09E667F3BCC908ULL, 0xBB67AE8584CAA73BULL, 0x3C6EF372FE94F82BULL,
    0xA54FF53A5F1D36F1ULL, 0x510E527FADE682D1ULL, 0x9B05688C2B3E6C1FULL,
    0x1F83D9ABFB41BD6BULL, 0x5BE0CD19137E2179ULL,
};

static const uint8_t SIGMA[12][16] = {
    {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15},
    {14, 10, 4, 8, 9, 15, 13, 6, 1, 12, 0, 2, 11, 7, 5, 3},
    {11, 8, 12, 0, 5, 2, 15, 13, 10, 14, 3, 6, 7, 1, 9, 4},
    {7, 9, 3, 1, 13, 12, 11, 14, 2, 6, 5, 10, 4, 0, 15, 8},
    {9, 0, 5, 7, 2, 4, 10, 15, 14, 1, 11, 12, 6, 8, 3, 13},
    {2, 12, 6, 10, 0, 11, 8, 3, 4, 13, 7, 5, 15, 14, 1, 9},
    {12, 5, 1, 15, 14, 13, 4, 10, 0, 7, 6, 3, 9, 2, 8, 11},
    {13, 11, 7, 14, 12, 1, 3, 9, 5, 0, 15, 4, 8, 6, 2, 10},
    {6, 15, 14, 9, 11, 3, 0, 8, 12, 2, 13, 7, 1, 4, 10, 5},
    {10, 2, 8, 4, 7, 6, 1, 5, 15, 11, 9, 14, 3, 12, 13, 0},
    {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15},
    {14, 10, 4, 8, 9, 15, 13, 6, 1, 12, 0, 2, 11, 7, 5, 3},
};

static inline uint64_t rotr64(uint64_t x, unsigned n) { return (x >> n) | (x << (64 - n)); }

static inline uint64_t load64_le(const uint8_t *p) {
    return (uint64_t)p[0] | ((uint64_t)p[1] << 8) | ((uint64_t)p[2] << 16) |
           ((uint64_t)p[3] << 24) | ((uint64_t)p[4] << 32) | ((uint64_t)p[5] << 40) |
           ((uint64_t)p[6] << 48) | ((uint64_t)p[7] << 56);
}

#define G(a, b, c, d, x, y)                                                               \
    do {                                                                                  \
        v[a] = v[a] + v[b] + (x);                                                         \
        v[d] = rotr64(v[d] ^ v[a], 32);                                                   \
        v[c] = v[c] + v[d];                                                               \
        v[b] = rotr64(v[b] ^ v[c], 24);                                                   \
        v[a] = v[a] + v[b] + (y);                                                         \
        v[d] = rotr64(v[d] ^ v[a], 16);                                                   \
        v[c] = v[c] + v[d];                                                               \
        v[b] = rotr64(v[b] ^ v[c], 63);                                                   \
    } while (0)

#define ROUND(r)                                                                          \
    do {                                                                                  \
        G(0, 4, 8, 12, m[SIGMA[r][0]], m[SIGMA[r][1]]);                                   \
        G(1, 5, 9, 13, m[SIGMA[r][2]], m[SIGMA[r][3]]);                                   \
        G(2, 6, 10, 14, m[SIGMA[r][4]], m[SIGMA[r][5]]);                                  \
        G(3, 7, 11, 15, m[SIGMA[r][6]], m[SIGMA[r][7]]);                                  \
        G(0, 5, 10, 15, m[SIGMA[r][8]], m[SIGMA[r][9]]);                                  \
        G(1, 6, 11, 12, m[SIGMA[r][10]], m[SIGMA[r][11]]);                                \
        G(2, 7, 8, 13, m[SIGMA[r][12]], m[SIGMA[r][13]]);                                 \
        G(3, 4, 9, 14, m[SIGMA[r][14]], m[SIGMA[r][15]]);                                 \
    } while (0)

/* F (RFC 7693 3.2): compress one 128-byte block into h; t is the byte count so far
 * (below 2**64: the high counter word stays 0), last marks the final block. */
static void compress(uint64_t h[8], const uint8_t block[BLOCK], uint64_t t, int last) {
    uint64_t m[16], v[16];
    for (int i = 0; i < 16; i++) m[i] = load64_le(block + 8 * i);
    for (int i = 0; i < 8; i++) {
        v[i] = h[i];
        v[i + 8] = IV[i];
    }
    v[12] ^= t;
    if (last) v[14] = ~v[14];
    /* the twelve rounds written out: each round's message words at constant places */
    ROUND(0);
    ROUND(1);
    ROUND(2);
    ROUND(3);
    ROUND(4);
    ROUND(5);
    ROUND(6);
    ROUND(7);
    ROUND(8);
    ROUND(9);
    ROUND(10);
    ROUND(11);
    for (int i = 0; i < 8; i++) h[i] ^= v[i] ^ v[i + 8];
}

/* A hash in progress: the state after `t` bytes, all of them in compressed blocks. */
typedef struct {
    uint64_t h[8];
    uint64_t t;
} Mid;

/* Compress every whole block of data[0:n] but the one holding the last byte (BLAKE2b
 * keeps that one for the final compression); returns how many bytes it consumed. */
static size_t absorb(Mid *mid, const uint8_t *data, size_t n) {
    size_t done = 0;
    while (n - done > BLOCK) {
        mid->t += BLOCK;
        compress(mid->h, data + done, mid->t, 0);
        done += BLOCK;
    }
    return done;
}

/* The digest's first 8 bytes read big-endian, after the final block data[0:n]
 * (1 <= n <= 128) on the state mid. */
static uint64_t finish(const Mid *mid, const uint8_t *data, size_t n) {
    uint8_t block[BLOCK];
    uint64_t h[8];
    memcpy(h, mid->h, sizeof h);
    memcpy(block, data, n);
    memset(block + n, 0, BLOCK - n);
    compress(h, block, mid->t + n, 1);
    uint64_t x = h[0]; /* the digest is h's bytes little-endian: byte i of h[0] */
    uint64_t be = 0;
    for (int i = 0; i < 8; i++) be = (be << 8) | ((x >> (8 * i)) & 0xFF);
    return be;
}

/* A uint64 as the nearest double, ties to even (what Python's int-to-float does),
 * written out rather than left to the compiler's implementation-defined conversion. */
static double to_double(uint64_t x) {
    if (x < (1ULL << 53)) return (double)x; /* exact */
    int bits = 64;
    while (!(x >> (bits - 1))) bits--;
    int drop = bits - 53; /* 1..11 low bits do not fit the 53-bit significand */
    uint64_t m = x >> drop, rest = x & ((1ULL << drop) - 1), half = 1ULL << (drop - 1);
    if (rest > half || (rest == half && (m & 1))) m++; /* m <= 2**53: still exact */
    return (double)m * (double)(1ULL << drop);          /* a power of two: exact */
}

static const double UNIT = 1.0 / 18446744073709551616.0; /* 2**-64, exact */

/* ---- the Keyed type ---------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    Mid keyed;       /* after the key block (keyed), or the initial state (unkeyed) */
    uint64_t empty;  /* the draw of no data */
    PyObject *key;   /* bytes: for the pure-Python fallback */
    PyObject *pure;  /* draws.PureKeyed(key), built at the first fallback */
} Keyed;

/* The draw of data[0:n], any n. */
static uint64_t draw(const Keyed *self, const uint8_t *data, size_t n) {
    if (n == 0) return self->empty;
    Mid mid = self->keyed;
    size_t done = absorb(&mid, data, n);
    return finish(&mid, data + done, n - done);
}

/* The draws of data[0:n-1] + b"0" and + b"1" (n >= 1; data[n-1] is scratch): the blocks
 * before the last are the same for both, so they are compressed once. */
static void draw_pair(const Keyed *self, uint8_t *data, size_t n, double out[2]) {
    Mid mid = self->keyed;
    size_t done = absorb(&mid, data, n);
    data[n - 1] = '0';
    out[0] = to_double(finish(&mid, data + done, n - done)) * UNIT;
    data[n - 1] = '1';
    out[1] = to_double(finish(&mid, data + done, n - done)) * UNIT;
}

/* draws.PureKeyed(key): a new reference, or NULL with its error set. */
static PyObject *new_pure(PyObject *key) {
    PyObject *draws = PyImport_ImportModule("commserver.core.draws");
    if (draws == NULL) return NULL;
    PyObject *cls = PyObject_GetAttrString(draws, "PureKeyed");
    Py_DECREF(draws);
    if (cls == NULL) return NULL;
    PyObject *pure = PyObject_CallOneArg(cls, key);
    Py_DECREF(cls);
    return pure;
}

static PyObject *pure_of(Keyed *self) {
    if (self->pure == NULL) self->pure = new_pure(self->key);
    return self->pure;
}

/* The same call on the pure-Python Keyed of this key. */
static PyObject *fallback(Keyed *self, const char *method, PyObject *const *args,
                          Py_ssize_t nargs, PyObject *kwnames) {
    PyObject *pure = pure_of(self);
    if (pure == NULL) return NULL;
    PyObject *bound = PyObject_GetAttrString(pure, method);
    if (bound == NULL) return NULL;
    PyObject *result = PyObject_Vectorcall(bound, args, (size_t)nargs, kwnames);
    Py_DECREF(bound);
    return result;
}

static PyObject *Keyed_new(PyTypeObject *type, PyObject *args, PyObject *kwds) {
    static char *names[] = {"key", NULL};
    PyObject *key;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O:Keyed", names, &key)) return NULL;
    if (!PyBytes_CheckExact(key) || PyBytes_GET_SIZE(key) > MAX_KEY) {
        /* hashlib's own error (or acceptance, for any other buffer) */
        PyObject *pure = new_pure(key);
        if (pure == NULL) return NULL;
        Py_DECREF(pure);
        key = PyBytes_FromObject(key);
        if (key == NULL) return NULL;
    } else {
        Py_INCREF(key);
    }
    Keyed *self = (Keyed *)type->tp_alloc(type, 0);
    if (self == NULL) {
        Py_DECREF(key);
        return NULL;
    }
    self->key = key;
    self->pure = NULL;
    size_t kk = (size_t)PyBytes_GET_SIZE(key);
    memcpy(self->keyed.h, IV, sizeof IV);
    self->keyed.h[0] ^= 0x01010000ULL ^ ((uint64_t)kk << 8) ^ DIGEST; /* parameter block */
    self->keyed.t = 0;
    uint8_t block[BLOCK] = {0};
    memcpy(block, PyBytes_AS_STRING(key), kk);
    if (kk) {
        /* no data: the key block is the final one */
        self->empty = finish(&self->keyed, block, BLOCK);
        self->keyed.t = BLOCK;
        compress(self->keyed.h, block, BLOCK, 0);
    } else {
        /* unkeyed and no data: one final block of zeros, counter 0 */
        uint64_t h[8];
        memcpy(h, self->keyed.h, sizeof h);
        compress(h, block, 0, 1);
        uint64_t x = h[0], be = 0;
        for (int i = 0; i < 8; i++) be = (be << 8) | ((x >> (8 * i)) & 0xFF);
        self->empty = be;
    }
    return (PyObject *)self;
}

static void Keyed_dealloc(Keyed *self) {
    Py_XDECREF(self->key);
    Py_XDECREF(self->pure);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

PyDoc_STRVAR(unit_doc, "unit(data) -> float\n\nThe uniform in [0, 1) of one draw's key bytes.");

static PyObject *Keyed_unit(Keyed *self, PyObject *const *args, Py_ssize_t nargs,
                            PyObject *kwnames) {
    if (nargs != 1 || kwnames != NULL || !PyBytes_CheckExact(args[0]))
        return fallback(self, "unit", args, nargs, kwnames);
    PyObject *data = args[0];
    uint64_t d = draw(self, (const uint8_t *)PyBytes_AS_STRING(data),
                      (size_t)PyBytes_GET_SIZE(data));
    return PyFloat_FromDouble(to_double(d) * UNIT);
}

static PyObject *pair_tuple(const double out[2]) {
    PyObject *first = PyFloat_FromDouble(out[0]);
    if (first == NULL) return NULL;
    PyObject *second = PyFloat_FromDouble(out[1]);
    if (second == NULL) {
        Py_DECREF(first);
        return NULL;
    }
    PyObject *tuple = PyTuple_New(2);
    if (tuple == NULL) {
        Py_DECREF(first);
        Py_DECREF(second);
        return NULL;
    }
    PyTuple_SET_ITEM(tuple, 0, first);
    PyTuple_SET_ITEM(tuple, 1, second);
    return tuple;
}

/* A buffer for one draw's key bytes: on the stack when short. */
typedef struct {
    uint8_t *bytes;
    size_t size;
    uint8_t local[512];
} Buffer;

static int buffer_reserve(Buffer *buf, size_t size) {
    if (size <= sizeof buf->local) {
        buf->bytes = buf->local;
    } else {
        buf->bytes = PyMem_Malloc(size);
        if (buf->bytes == NULL) {
            PyErr_NoMemory();
            return -1;
        }
    }
    buf->size = size;
    return 0;
}

static void buffer_release(Buffer *buf) {
    if (buf->bytes != buf->local) PyMem_Free(buf->bytes);
}

PyDoc_STRVAR(pair_doc,
             "pair(head) -> tuple[float, float]\n\n"
             "(unit(head + b\"0\"), unit(head + b\"1\")): draws 0 and 1 of one key.");

static PyObject *Keyed_pair(Keyed *self, PyObject *const *args, Py_ssize_t nargs,
                            PyObject *kwnames) {
    if (nargs != 1 || kwnames != NULL || !PyBytes_CheckExact(args[0]))
        return fallback(self, "pair", args, nargs, kwnames);
    size_t n = (size_t)PyBytes_GET_SIZE(args[0]);
    Buffer buf;
    if (buffer_reserve(&buf, n + 1) < 0) return NULL;
    memcpy(buf.bytes, PyBytes_AS_STRING(args[0]), n);
    double out[2];
    draw_pair(self, buf.bytes, n + 1, out);
    buffer_release(&buf);
    return pair_tuple(out);
}

/* An exact int's decimal digits, as b"%d" writes them: in C within long long range,
 * else str(value) (which raises what b"%d" raises past sys.get_int_max_str_digits()). */
typedef struct {
    const char *text;
    Py_ssize_t size;
    PyObject *str; /* holds text when it came from str() */
    char local[24];
} Digits;

static int digits_of(PyObject *value, Digits *out) {
    int overflow = 0;
    long long v = PyLong_AsLongLongAndOverflow(value, &overflow);
    out->str = NULL;
    if (!overflow) {
        if (v == -1 && PyErr_Occurred()) return -1;
        char reversed[24];
        size_t n = 0, len = 0;
        unsigned long long u = v < 0 ? 0ULL - (unsigned long long)v : (unsigned long long)v;
        do {
            reversed[n++] = (char)('0' + u % 10);
            u /= 10;
        } while (u);
        if (v < 0) out->local[len++] = '-';
        while (n) out->local[len++] = reversed[--n];
        out->text = out->local;
        out->size = (Py_ssize_t)len;
        return 0;
    }
    out->str = PyObject_Str(value);
    if (out->str == NULL) return -1;
    out->text = PyUnicode_AsUTF8AndSize(out->str, &out->size);
    if (out->text == NULL) {
        Py_CLEAR(out->str);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(copy_pairs_doc,
             "copy_pairs(stream, sender, seq, receivers) -> list[float]\n\n"
             "Draws 0 and 1 of copy 0 in stream for each receiver of one message, flat:\n"
             "[u0(r0), u1(r0), u0(r1), u1(r1), ...], each equal to draws.copy_uniform.");

/* The draws of every receiver after the key bytes' start ("%d\x01%s\x00%d\x00"). */
static PyObject *receivers_pairs(Keyed *self, Buffer *buf, size_t start, PyObject **items,
                                 Py_ssize_t count) {
    PyObject *out = PyList_New(2 * count);
    if (out == NULL) return NULL;
    for (Py_ssize_t i = 0; i < count; i++) {
        Py_ssize_t len;
        const char *receiver = PyUnicode_AsUTF8AndSize(items[i], &len); /* checked before */
        size_t n = start;
        memcpy(buf->bytes + n, receiver, (size_t)len);
        n += (size_t)len;
        memcpy(buf->bytes + n, "\0000\000", 3); /* "\x000\x00" */
        n += 4;                                  /* and k, written by draw_pair */
        double pair[2];
        draw_pair(self, buf->bytes, n, pair);
        for (int k = 0; k < 2; k++) {
            PyObject *value = PyFloat_FromDouble(pair[k]);
            if (value == NULL) {
                Py_DECREF(out);
                return NULL;
            }
            PyList_SET_ITEM(out, 2 * i + k, value);
        }
    }
    return out;
}

static PyObject *Keyed_copy_pairs(Keyed *self, PyObject *const *args, Py_ssize_t nargs,
                                  PyObject *kwnames) {
    if (nargs != 4 || kwnames != NULL || !PyUnicode_CheckExact(args[1]) ||
        !PyLong_CheckExact(args[2]) ||
        !(PyList_CheckExact(args[3]) || PyTuple_CheckExact(args[3])))
        return fallback(self, "copy_pairs", args, nargs, kwnames);
    Py_ssize_t sender_len;
    const char *sender = PyUnicode_AsUTF8AndSize(args[1], &sender_len);
    PyObject *receivers = args[3];
    Py_ssize_t count = PySequence_Fast_GET_SIZE(receivers);
    PyObject **items = PySequence_Fast_ITEMS(receivers);
    size_t longest = 0;
    int plain = sender != NULL;
    for (Py_ssize_t i = 0; plain && i < count; i++) {
        Py_ssize_t len;
        if (!PyUnicode_CheckExact(items[i]) || PyUnicode_AsUTF8AndSize(items[i], &len) == NULL)
            plain = 0;
        else if ((size_t)len > longest)
            longest = (size_t)len;
    }
    if (!plain) { /* a surrogate or a name not a str: the pure Keyed's own error */
        PyErr_Clear();
        return fallback(self, "copy_pairs", args, nargs, kwnames);
    }
    /* int(stream), as the pure Keyed formats it (an IntEnum's value) */
    PyObject *stream_int = PyNumber_Long(args[0]);
    if (stream_int == NULL) return NULL;
    Digits stream, seq;
    int failed = digits_of(stream_int, &stream);
    Py_DECREF(stream_int);
    if (failed) return NULL;
    if (digits_of(args[2], &seq) < 0) {
        Py_XDECREF(stream.str);
        return NULL;
    }
    Buffer buf;
    PyObject *out = NULL;
    size_t size = (size_t)stream.size + 1 + (size_t)sender_len + 1 + (size_t)seq.size + 1;
    if (buffer_reserve(&buf, size + longest + 4) == 0) {
        size_t start = 0;
        memcpy(buf.bytes, stream.text, (size_t)stream.size);
        start += (size_t)stream.size;
        buf.bytes[start++] = 0x01;
        memcpy(buf.bytes + start, sender, (size_t)sender_len);
        start += (size_t)sender_len;
        buf.bytes[start++] = 0x00;
        memcpy(buf.bytes + start, seq.text, (size_t)seq.size);
        start += (size_t)seq.size;
        buf.bytes[start++] = 0x00;
        out = receivers_pairs(self, &buf, start, items, count);
        buffer_release(&buf);
    }
    Py_XDECREF(stream.str);
    Py_XDECREF(seq.str);
    return out;
}

static PyMethodDef Keyed_methods[] = {
    {"unit", (PyCFunction)(void (*)(void))Keyed_unit, METH_FASTCALL | METH_KEYWORDS, unit_doc},
    {"pair", (PyCFunction)(void (*)(void))Keyed_pair, METH_FASTCALL | METH_KEYWORDS, pair_doc},
    {"copy_pairs", (PyCFunction)(void (*)(void))Keyed_copy_pairs, METH_FASTCALL | METH_KEYWORDS,
     copy_pairs_doc},
    {NULL, NULL, 0, NULL},
};

PyDoc_STRVAR(Keyed_doc,
             "Keyed(key)\n\n"
             "A key's BLAKE2b draws (draws.Keyed in C): the state after the key block is\n"
             "computed once, so a draw of up to 128 bytes costs one compression.");

static PyTypeObject KeyedType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "commserver.core._draws.Keyed",
    .tp_basicsize = sizeof(Keyed),
    .tp_dealloc = (destructor)Keyed_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = Keyed_doc,
    .tp_methods = Keyed_methods,
    .tp_new = Keyed_new,
};

static struct PyModuleDef draws_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "commserver.core._draws",
    .m_doc = "draws.Keyed in C: keyed BLAKE2b draws, the same numbers as the pure Python.",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__draws(void) {
    if (PyType_Ready(&KeyedType) < 0) return NULL;
    PyObject *module = PyModule_Create(&draws_module);
    if (module == NULL) return NULL;
    Py_INCREF(&KeyedType);
    if (PyModule_AddObject(module, "Keyed", (PyObject *)&KeyedType) < 0) {
        Py_DECREF(&KeyedType);
        Py_DECREF(module);
        return NULL;
    }
    return module;
}
