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
 * One pass, memory flat whatever the length: a line is read, its fields split at commas,
 * the columns the step needs parsed with strtod (the whole field: "nan", "inf" accepted, as
 * Python's float()), the step run, and the row written (t, outputs, status, states after the
 * step) with fastfmt.h's exact texts in repr's layout into a 1 MiB stdio buffer: t as the
 * double it is, the step's values as the build's type (the float build's as float32s, as
 * numpy prints them: each reads back as the same float).
 * The caller writes into a temporary file and renames it when this returns 0, so a bad
 * line leaves no partial output. */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "creplay_glue.h"
#include "fastfmt.h"

#define CR_ALLOC(n) ((n) > 0 ? (n) : 1)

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

/* stats: [0] rows, [1] rows with a non-finite input, [2] the first of them (-1: none),
 * [3] steps whose status has `refused_mask`, [4] the first of them, [5] the file line (1-based)
 * of a bad line, [6] its field.  cols[j] for field j of a line: -2 the t column, -1 not read,
 * i >= 0 input i.  Returns 0, -1 a bad line (stats[5], stats[6]), -2 a file error (errno). */
int32_t creplay_csv(const char *in_path, const char *out_path, const char *header, const int32_t *cols,
                    int32_t n_cols, uint32_t refused_mask, int64_t *stats)
{
    FILE *fi = fopen(in_path, "rb");
    if (!fi) return -2;
    FILE *fo = fopen(out_path, "wb");
    if (!fo) { fclose(fi); return -2; }
    static char obuf[1 << 20];
    setvbuf(fo, obuf, _IOFBF, sizeof obuf);
    char *line = NULL;
    size_t cap = 0;
    ssize_t len;
    int32_t rc = 0;
    int64_t lineno = 0;
    for (int i = 0; i < 7; ++i) stats[i] = 0;
    stats[2] = stats[4] = -1;
    fputs(header, fo);
    fputc('\n', fo);

    cr_state_t s;
    cr_inputs_t in;
    cr_outputs_t out;
    cr_init(&s);
    double meas[CR_ALLOC(CR_N_IN)], vals[CR_ALLOC(CR_N_OUT + CR_N_ST)];
    char row[(CR_N_OUT + CR_N_ST + 2) * LNOC_FMT_MAX + 32];

    while ((len = getline(&line, &cap, fi)) != -1) {
        ++lineno;
        if (lineno == 1) continue;                 /* the header, checked by the caller */
        while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) line[--len] = '\0';
        if (len == 0) continue;                    /* a blank line (e.g. at the end) */
        double t = 0.0;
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
                if (cols[field] == -2) t = v; else meas[cols[field]] = v;
                ++seen;
            }
            ++field;
            if (!end) break;
            p = end + 1;
        }
        int need = 0;
        for (int j = 0; j < n_cols; ++j) need += cols[j] != -1;
        if (bad || seen < need) {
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
        cr_read_outputs(&out, vals);
        cr_read_states(&s, vals + CR_N_OUT);
        char *q = row;
        q += lnoc_fmt(t, q);
        for (int i = 0; i < CR_N_OUT; ++i) { *q++ = ','; q += CR_FMT(vals[i], q); }
        q += sprintf(q, ",%u", status);
        for (int i = 0; i < CR_N_ST; ++i) { *q++ = ','; q += CR_FMT(vals[CR_N_OUT + i], q); }
        *q++ = '\n';
        fwrite(row, 1, (size_t)(q - row), fo);
        ++stats[0];
    }
    free(line);
    fclose(fi);
    if (fclose(fo) != 0 && rc == 0) rc = -2;
    return rc;
}
