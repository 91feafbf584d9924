/* The host closed loop: N samples of the generated controller step and the plant, in C.
 *
 * Compiled by host_tools/sil/cloop.py together with the generated <name>.c (its own
 * object, built with the flags of the SIL's host build, so the step is the same machine
 * code as the one CController loads) and, for a registered plant, its C (motor.c).
 * cloop_glue.h, written by cloop.py for one model, gives:
 *
 *   CL_N_X, CL_N_U, CL_N_Y, CL_N_IN, CL_N_OUT, CL_N_ST, CL_N_EST   sizes
 *   CL_SAT_MASK       the step's "saturated" status bit (0 when it has none)
 *   CL_PLANT_NOISY    1 when the scenario's sensor noise applies to this plant
 *   cl_state_t, cl_inputs_t, cl_outputs_t, cl_ctrl_init, cl_ctrl_step
 *   cl_x0[], cl_load_inputs, cl_read_u, cl_read_ref0, cl_read_outputs,
 *   cl_read_states, cl_read_estimates
 *   cl_plant_apply, cl_plant_advance, cl_plant_sense, cl_plant_output
 *   (and, with CL_PLANT_SENSORS defined, cl_plant_sensors: the I/O map's sensors after the noise)
 *
 * One sample k, as host_tools/sil/run.py `run_closed_loop` does it:
 *   meas = sense(x) (+ noise); status = step(meas); y = output(x); e = ref0 - y;
 *   record; window statistics (estimates after the step);
 *   stop if u or x is non-finite or max |x| > 1e6 (the sample is recorded);
 *   applied = apply(u); RK4 over h -- with a latency, the previous applied input for
 *   `latency` s in n_old sub-steps, then the new one for h - latency in n_new.
 *
 * Sensor noise: N(0, noise^2) from xoshiro256** seeded by splitmix64(seed), Gaussian by
 * Marsaglia's polar method.  The sequence is not Python's random.gauss sequence.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "cloop_glue.h"

#define CL_ALLOC(n) ((n) > 0 ? (n) : 1)
/* a window row: steps, mean |e|, max |e|, saturated fraction, t of its last sample,
 * then the estimates at its end, their minima, their maxima */
#define CL_WIN_COLS (5 + 3 * CL_N_EST)

typedef struct {
    double h, latency, noise;
    int32_t n_full, n_old, n_new;
    int64_t window;
    int64_t k;            /* samples done */
    int64_t diverged_at;  /* the sample at which the run stopped, -1 while it runs */
    double x[CL_N_X];
    double prev[CL_N_U];
    cl_state_t s;
    uint64_t rng[4];
    int32_t has_spare;
    double spare;
    int64_t w_n, w_sat;
    double w_sum, w_max;
    double w_emin[CL_ALLOC(CL_N_EST)], w_emax[CL_ALLOC(CL_N_EST)], w_eend[CL_ALLOC(CL_N_EST)];
} cloop_t;

static uint64_t splitmix64(uint64_t *z)
{
    uint64_t r = (*z += 0x9E3779B97F4A7C15ull);
    r = (r ^ (r >> 30)) * 0xBF58476D1CE4E5B9ull;
    r = (r ^ (r >> 27)) * 0x94D049BB133111EBull;
    return r ^ (r >> 31);
}

static uint64_t rotl(uint64_t v, int k) { return (v << k) | (v >> (64 - k)); }

static uint64_t xoshiro(cloop_t *c)
{
    uint64_t *s = c->rng;
    const uint64_t r = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = rotl(s[3], 45);
    return r;
}

static double gauss(cloop_t *c)
{
    if (c->has_spare) { c->has_spare = 0; return c->spare; }
    double a, b, q;
    do {
        a = 2.0 * (double)(xoshiro(c) >> 11) * 0x1.0p-53 - 1.0;
        b = 2.0 * (double)(xoshiro(c) >> 11) * 0x1.0p-53 - 1.0;
        q = a * a + b * b;
    } while (q >= 1.0 || q == 0.0);
    const double m = sqrt(-2.0 * log(q) / q);
    c->spare = b * m;
    c->has_spare = 1;
    return a * m;
}

size_t cloop_sizes(int32_t *sizes)
{
    sizes[0] = CL_N_X; sizes[1] = CL_N_U; sizes[2] = CL_N_Y; sizes[3] = CL_N_IN;
    sizes[4] = CL_N_OUT; sizes[5] = CL_N_ST; sizes[6] = CL_N_EST; sizes[7] = CL_WIN_COLS;
    return sizeof(cloop_t);
}

cloop_t *cloop_new(void) { return (cloop_t *)calloc(1, sizeof(cloop_t)); }

void cloop_free(cloop_t *c) { free(c); }

static void window_reset(cloop_t *c)
{
    c->w_n = c->w_sat = 0;
    c->w_sum = c->w_max = 0.0;
}

/* Restart: controller from its init, plant from x0; latency 0 uses n_full sub-steps. */
void cloop_init(cloop_t *c, double h, double latency, int32_t n_full, int32_t n_old, int32_t n_new, double noise,
                uint64_t seed, int64_t window)
{
    double zero[CL_N_U] = {0.0};
    memset(c, 0, sizeof *c);
    c->h = h; c->latency = latency; c->noise = noise;
    c->n_full = n_full; c->n_old = n_old; c->n_new = n_new;
    c->window = window > 0 ? window : INT64_MAX;
    c->diverged_at = -1;
    for (int i = 0; i < CL_N_X; ++i) c->x[i] = cl_x0[i];
    cl_plant_apply(zero, c->prev);  /* what the actuator holds before the first sample */
    cl_ctrl_init(&c->s);
    uint64_t z = seed;
    for (int i = 0; i < 4; ++i) c->rng[i] = splitmix64(&z);
    window_reset(c);
}

int64_t cloop_steps(const cloop_t *c) { return c->k; }

int64_t cloop_diverged_at(const cloop_t *c) { return c->diverged_at; }

void cloop_plant_state(const cloop_t *c, double *x) { memcpy(x, c->x, sizeof c->x); }

static void window_flush(cloop_t *c, double *win, int64_t max_win, int64_t *n_win)
{
    if (c->w_n == 0) return;
    if (win && *n_win < max_win) {
        double *row = win + *n_win * CL_WIN_COLS;
        row[0] = (double)c->w_n;
        row[1] = c->w_sum / (double)c->w_n;
        row[2] = c->w_max;
        row[3] = (double)c->w_sat / (double)c->w_n;
        row[4] = (double)(c->k - 1) * c->h;
        for (int i = 0; i < CL_N_EST; ++i) {
            row[5 + i] = c->w_eend[i];
            row[5 + CL_N_EST + i] = c->w_emin[i];
            row[5 + 2 * CL_N_EST + i] = c->w_emax[i];
        }
    }
    ++*n_win;
    window_reset(c);
}

/* Run up to n samples from where the loop stands.  Completed windows are written to win
 * (rows of CL_WIN_COLS, at most max_win; *n_win counts them); with flush the partial
 * window at the end is written too.  rec_* (NULL: not recorded) get one row per sample
 * of this call: true outputs y, controller inputs, outputs, states after the step, status.
 * Returns the samples run (fewer than n when the run diverged). */
int64_t cloop_run(cloop_t *c, int64_t n, int32_t flush, double *win, int64_t max_win, int64_t *n_win,
                  double *rec_y, double *rec_in, double *rec_out, double *rec_st, int32_t *rec_status)
{
    double meas[CL_ALLOC(CL_N_IN)], u[CL_N_U], applied[CL_N_U], y[CL_N_Y], ref[CL_N_Y];
    double est[CL_ALLOC(CL_N_EST)];
    cl_inputs_t in;
    cl_outputs_t out;
    int64_t done = 0;
    *n_win = 0;
    while (done < n && c->diverged_at < 0) {
        cl_plant_sense(c->x, meas);
        if (CL_PLANT_NOISY && c->noise > 0.0)
            for (int i = 0; i < CL_N_IN; ++i) meas[i] += c->noise * gauss(c);
#ifdef CL_PLANT_SENSORS
        cl_plant_sensors(meas);   /* the I/O map's sensors (host_tools/sil/io_models.py) quantise */
#endif
        cl_load_inputs(&in, meas);
        const unsigned status = cl_ctrl_step(&c->s, &in, &out);
        cl_plant_output(c->x, y);
        cl_read_ref0(&out, ref);
        double e;
        if (CL_N_Y == 1) {
            e = fabs(ref[0] - y[0]);
        } else {
            double q = 0.0;
            for (int i = 0; i < CL_N_Y; ++i) q += (ref[i] - y[i]) * (ref[i] - y[i]);
            e = sqrt(q);
        }
        cl_read_u(&out, u);
        if (rec_y) {
            for (int i = 0; i < CL_N_Y; ++i) rec_y[done * CL_N_Y + i] = y[i];
            for (int i = 0; i < CL_N_IN; ++i) rec_in[done * CL_N_IN + i] = meas[i];
            cl_read_outputs(&out, rec_out + done * CL_N_OUT);
            cl_read_states(&c->s, rec_st + done * CL_N_ST);
            rec_status[done] = (int32_t)status;
        }
        cl_read_estimates(&c->s, est);
        if (c->w_n == 0) {
            c->w_max = e;
            for (int i = 0; i < CL_N_EST; ++i) c->w_emin[i] = c->w_emax[i] = est[i];
        } else {
            if (e > c->w_max || e != e) c->w_max = e;
            for (int i = 0; i < CL_N_EST; ++i) {
                if (est[i] < c->w_emin[i] || est[i] != est[i]) c->w_emin[i] = est[i];
                if (est[i] > c->w_emax[i] || est[i] != est[i]) c->w_emax[i] = est[i];
            }
        }
        for (int i = 0; i < CL_N_EST; ++i) c->w_eend[i] = est[i];
        c->w_sum += e;
        c->w_sat += (status & CL_SAT_MASK) != 0u;
        ++c->w_n;
        ++c->k;
        ++done;

        int bad = 0;
        for (int i = 0; i < CL_N_U; ++i) bad |= !isfinite(u[i]);
        for (int i = 0; i < CL_N_X; ++i) bad |= !isfinite(c->x[i]) || fabs(c->x[i]) > 1e6;
        if (bad) {
            c->diverged_at = c->k - 1;
            window_flush(c, win, max_win, n_win);
            break;
        }
        cl_plant_apply(u, applied);
        if (c->latency <= 0.0) {
            cl_plant_advance(c->x, applied, c->h, c->n_full);
        } else {
            cl_plant_advance(c->x, c->prev, c->latency, c->n_old);
            cl_plant_advance(c->x, applied, c->h - c->latency, c->n_new);
        }
        memcpy(c->prev, applied, sizeof applied);
        if (c->w_n >= c->window) window_flush(c, win, max_win, n_win);
    }
    if (flush) window_flush(c, win, max_win, n_win);
    return done;
}
