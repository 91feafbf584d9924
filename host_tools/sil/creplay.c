/* The batched replay on the host: a CSV of controller inputs through the generated step,
 * streamed to a CSV of outputs, in C (`lnoc replay --target host-float|host-double`).
 *
 * Compiled by host_tools/sil/creplay.py with the generated <name>.c (its own object, the
 * SIL's host flags: the same machine code as the step CController loads) and
 * creplay_glue.h, written there for one model:
 *
 *   CR_N_IN, CR_N_OUT, CR_N_ST   sizes
 *   cr_state_t, cr_inputs_t, cr_outputs_t, cr_init, cr_step
 *   cr_load_inputs(in, double *), cr_read_outputs(out, double *), cr_read_states(s, double *)
 *
 * One streaming pass on two threads, memory flat whatever the length.  The calling thread
 * reads the input a line at a time, splits the fields at commas, parses the columns the step
 * needs with strtod (the whole field: "nan", "inf" accepted, as Python's float()), runs the
 * step and keeps the row's numbers (t, outputs, status, states after the step) in a block of
 * CR_BLOCK rows; a ring of CR_RING blocks hands them to the formatting: fastfmt.h's exact
 * texts in repr's layout (t as the double it is, the step's values as the build's type: the
 * float build's as float32s, as numpy prints them, each reading back as the same float).
 * Formatting a block (the larger part of the work) is done by whichever thread is free: a
 * helper thread, and the reader whenever the ring is full; blocks are written in order, by
 * one thread at a time, so the file is the same bytes as one thread would write.  Without
 * the helper (pthread_create failed) the reader does it all.
 * The caller writes into a temporary file and renames it when this returns 0, so a bad
 * line leaves no partial output. */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "creplay_glue.h"
#include "fastfmt.h"

#define CR_ALLOC(n) ((n) > 0 ? (n) : 1)
#define CR_NV CR_ALLOC(CR_N_OUT + CR_N_ST)
#define CR_BLOCK 4096                                  /* rows per block */
#define CR_RING 6                                      /* blocks in flight */
#define CR_ROW_MAX ((CR_N_OUT + CR_N_ST + 2) * LNOC_FMT_MAX + 32)

/* the texts of fastfmt.h, for its tests */
int creplay_format(double x, char *buf) { return lnoc_fmt(x, buf); }
int creplay_format_f32(float x, char *buf) { return lnoc_fmt_f32(x, buf); }

/* The step's values: in the float build the shortest text of each float32 (it reads back as
 * that float exactly), in the double build the double's. */
#if CR_FLOAT
#define CR_FMT(v, q) lnoc_fmt_f32((float)(v), (q))
#else
#define CR_FMT(v, q) lnoc_fmt((v), (q))
#endif

enum { CR_FREE, CR_STEPPED, CR_FORMATTING, CR_FORMATTED };

typedef struct {
    int state;
    int n;                                             /* rows held */
    double t[CR_BLOCK];
    double v[CR_BLOCK][CR_NV];                         /* outputs, then states after the step */
    unsigned status[CR_BLOCK];
    size_t len;                                        /* bytes of text */
    char text[CR_BLOCK * CR_ROW_MAX];
} cr_block_t;

typedef struct {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    cr_block_t *ring;
    int64_t produced, written;                         /* blocks handed over, blocks written */
    int done, abort, writing, write_error;
    int fd;
} cr_pipe_t;

/* ",1234" of a status word, as printf's "%u" writes it */
static int cr_fmt_uint(unsigned x, char *q)
{
    char tmp[12];
    int n = 0;
    do { tmp[n++] = (char)('0' + x % 10u); x /= 10u; } while (x);
    for (int i = 0; i < n; ++i) q[i] = tmp[n - 1 - i];
    return n;
}

static void cr_format_block(cr_block_t *b)
{
    char *q = b->text;
    for (int r = 0; r < b->n; ++r) {
        const double *vals = b->v[r];
        q += lnoc_fmt(b->t[r], q);
        for (int i = 0; i < CR_N_OUT; ++i) { *q++ = ','; q += CR_FMT(vals[i], q); }
        *q++ = ',';
        q += cr_fmt_uint(b->status[r], q);
        for (int i = 0; i < CR_N_ST; ++i) { *q++ = ','; q += CR_FMT(vals[CR_N_OUT + i], q); }
        *q++ = '\n';
    }
    b->len = (size_t)(q - b->text);
}

static int cr_write_all(int fd, const char *p, size_t n)
{
    while (n > 0) {
        const ssize_t k = write(fd, p, n);
        if (k < 0) { if (errno == EINTR) continue; return -1; }
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

/* One unit of work, called and returning with p->mu held: write the next block in order if
 * it is formatted and no one is writing, else format the oldest stepped block.  0: nothing to do. */
static int cr_work(cr_pipe_t *p)
{
    if (p->written < p->produced && !p->writing) {
        cr_block_t *b = &p->ring[p->written % CR_RING];
        if (b->state == CR_FORMATTED) {
            p->writing = 1;
            pthread_mutex_unlock(&p->mu);
            const int err = p->write_error ? 0 : cr_write_all(p->fd, b->text, b->len);
            pthread_mutex_lock(&p->mu);
            if (err) { p->write_error = 1; p->abort = 1; }
            b->state = CR_FREE;
            ++p->written;
            p->writing = 0;
            pthread_cond_broadcast(&p->cv);
            return 1;
        }
    }
    for (int64_t k = p->written; k < p->produced; ++k) {
        cr_block_t *b = &p->ring[k % CR_RING];
        if (b->state != CR_STEPPED) continue;
        b->state = CR_FORMATTING;
        pthread_mutex_unlock(&p->mu);
        cr_format_block(b);
        pthread_mutex_lock(&p->mu);
        b->state = CR_FORMATTED;
        pthread_cond_broadcast(&p->cv);
        return 1;
    }
    return 0;
}

/* Work until cond(p) holds or the run aborts (p->mu held). */
#define CR_WORK_UNTIL(p, cond)                                      \
    while (!(p)->abort && !(cond)) {                                \
        if (!cr_work(p)) pthread_cond_wait(&(p)->cv, &(p)->mu);     \
    }

static void *cr_helper(void *arg)
{
    cr_pipe_t *p = arg;
    pthread_mutex_lock(&p->mu);
    CR_WORK_UNTIL(p, p->done && p->written == p->produced);
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

/* Hand a filled block over (p->mu not held). */
static void cr_submit(cr_pipe_t *p, cr_block_t *b)
{
    pthread_mutex_lock(&p->mu);
    b->state = CR_STEPPED;
    ++p->produced;
    pthread_cond_broadcast(&p->cv);
    pthread_mutex_unlock(&p->mu);
}

/* The next free block, working while the ring is full; NULL if the run aborted. */
static cr_block_t *cr_next_block(cr_pipe_t *p)
{
    pthread_mutex_lock(&p->mu);
    CR_WORK_UNTIL(p, p->produced - p->written < CR_RING);
    cr_block_t *b = p->abort ? NULL : &p->ring[p->produced % CR_RING];
    pthread_mutex_unlock(&p->mu);
    if (b) b->n = 0;
    return b;
}

/* Parse one line's fields into t and meas: 0, or -1 (a field not numeric, or too few fields;
 * *field: the fields seen). */
static int cr_parse_line(char *line, const int32_t *cols, int32_t n_cols, int32_t need, double *t, double *meas,
                         int32_t *field_out)
{
    int32_t field = 0, seen = 0;
    char *p = line;
    int bad = 0;
    for (;;) {
        char *end = strchr(p, ',');
        if (end) *end = '\0';
        if (field < n_cols && cols[field] != -1) {
            char *stop;
            errno = 0;
            double v = strtod(p, &stop);
            while (*stop == ' ') ++stop;
            if (stop == p || *stop != '\0') { bad = 1; break; }
            if (cols[field] == -2) *t = v; else meas[cols[field]] = v;
            ++seen;
        }
        ++field;
        if (!end) break;
        p = end + 1;
    }
    *field_out = field;
    return (bad || seen < need) ? -1 : 0;
}

/* stats: [0] rows, [1] rows with a non-finite input, [2] the first of them (-1: none),
 * [3] steps whose status has `refused_mask`, [4] the first of them, [5] the file line (1-based)
 * of a bad line, [6] its field (-1: the line has a NUL byte).  cols[j] for field j of a line: -2 the t column, -1 not read,
 * i >= 0 input i.  two_threads 0: all on the calling thread (the tests compare the bytes).
 * Returns 0, -1 a bad line (stats[5], stats[6]), -2 a file error (errno). */
int32_t creplay_csv(const char *in_path, const char *out_path, const char *header, const int32_t *cols,
                    int32_t n_cols, uint32_t refused_mask, int32_t two_threads, int64_t *stats)
{
    FILE *fi = fopen(in_path, "rb");
    if (!fi) return -2;
    cr_pipe_t pipe_ = {.fd = open(out_path, O_WRONLY | O_CREAT | O_TRUNC, 0666)};
    cr_pipe_t *p = &pipe_;
    p->ring = calloc(CR_RING, sizeof *p->ring);
    if (p->fd < 0 || !p->ring) {
        fclose(fi);
        if (p->fd >= 0) close(p->fd);
        free(p->ring);
        return -2;
    }
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->cv, NULL);
    for (int i = 0; i < 7; ++i) stats[i] = 0;
    stats[2] = stats[4] = -1;
    int32_t rc = 0;
    if (cr_write_all(p->fd, header, strlen(header)) || cr_write_all(p->fd, "\n", 1)) rc = -2;
    pthread_t helper;
    lnoc_fmt_init();   /* the formatters' power table, filled before a second thread can read it */
    const int threaded = rc == 0 && two_threads && pthread_create(&helper, NULL, cr_helper, p) == 0;

    char *line = NULL;
    size_t cap = 0;
    ssize_t len;
    int64_t lineno = 0;
    int32_t need = 0;
    for (int j = 0; j < n_cols; ++j) need += cols[j] != -1;
    cr_state_t s;
    cr_inputs_t in;
    cr_outputs_t out;
    cr_init(&s);
    double meas[CR_ALLOC(CR_N_IN)];
    cr_block_t *b = rc == 0 ? cr_next_block(p) : NULL;

    while (b && (len = getline(&line, &cap, fi)) != -1) {
        ++lineno;
        if (lineno == 1) continue;                 /* the header, checked by the caller */
        while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) line[--len] = '\0';
        if (len == 0) continue;                    /* a blank line (e.g. at the end) */
        double t = 0.0;
        int32_t field;
        if (memchr(line, '\0', (size_t)len)) {    /* strtod would stop there: the rest unread, silently */
            stats[5] = lineno;
            stats[6] = -1;
            rc = -1;
            break;
        }
        if (cr_parse_line(line, cols, n_cols, need, &t, meas, &field)) {
            stats[5] = lineno;
            stats[6] = field;
            rc = -1;
            break;
        }
        int finite = 1;
        for (int i = 0; i < CR_N_IN; ++i) finite &= isfinite(meas[i]) != 0;
        const int64_t k = stats[0];
        if (!finite) { if (stats[2] < 0) stats[2] = k; ++stats[1]; }
        cr_load_inputs(&in, meas);
        const unsigned status = cr_step(&s, &in, &out);
        if (status & refused_mask) { if (stats[4] < 0) stats[4] = k; ++stats[3]; }
        const int r = b->n++;
        b->t[r] = t;
        b->status[r] = status;
        cr_read_outputs(&out, b->v[r]);
        cr_read_states(&s, b->v[r] + CR_N_OUT);
        ++stats[0];
        if (b->n == CR_BLOCK) {
            cr_submit(p, b);
            b = cr_next_block(p);
        }
    }
    if (b && b->n > 0 && rc == 0) cr_submit(p, b);
    pthread_mutex_lock(&p->mu);
    if (rc != 0) p->abort = 1;
    p->done = 1;
    pthread_cond_broadcast(&p->cv);
    CR_WORK_UNTIL(p, p->written == p->produced);
    const int write_error = p->write_error;
    pthread_mutex_unlock(&p->mu);
    if (threaded) pthread_join(helper, NULL);
    free(line);
    free(p->ring);
    pthread_mutex_destroy(&p->mu);
    pthread_cond_destroy(&p->cv);
    const int read_error = ferror(fi);
    fclose(fi);
    if ((close(p->fd) != 0 || write_error || read_error) && rc == 0) rc = -2;
    return rc;
}
