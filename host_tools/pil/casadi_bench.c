/* The CasADi anchor's bench harness (`lnoc bench --vs casadi`): the function CasADi generated
 * from a model's step, driven over the UART like firmware/replay.c drives <model>_step.
 *
 * On start it sends a hello  5A 52 n_in n_out n_x.  Then, per step, the host sends
 * A5 + n_in little-endian floats (the controller inputs, then the values the harness passes:
 * host_tools/pil/casadi_anchor.py) and receives  5A + n_out floats (y) + n_x floats (the next
 * state) + the cycles of the call (2 bytes, little-endian, Timer1 as replay.c reads it).
 * The state is double-buffered: the call reads x from one buffer and writes x_next into the
 * other, then the two pointers swap, so a step copies nothing.  anchor_config.h (written by
 * casadi_anchor.py) names the function, its sizes and the initial x and p. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "anchor_config.h"
#include "timing.h"
#include "uart.h"

#ifndef LNOC_REPLAY_BAUD
#define LNOC_REPLAY_BAUD 1000000UL
#endif
#define AT_LEAST_1(n) ((n) > 0 ? (n) : 1)

typedef char counts_fit_the_hello[(ANCHOR_N_IN < 256 && ANCHOR_N_OUT < 256 && ANCHOR_N_X < 256) ? 1 : -1];

static casadi_real in[AT_LEAST_1(ANCHOR_N_IN)], y[AT_LEAST_1(ANCHOR_N_OUT)];
static casadi_real xa[AT_LEAST_1(ANCHOR_N_X)], xb[AT_LEAST_1(ANCHOR_N_X)], p[AT_LEAST_1(ANCHOR_N_P)];
static casadi_real w[AT_LEAST_1(ANCHOR_SZ_W)];
static casadi_int iw[AT_LEAST_1(ANCHOR_SZ_IW)];
static const casadi_real *arg[AT_LEAST_1(ANCHOR_SZ_ARG)];
static casadi_real *res[AT_LEAST_1(ANCHOR_SZ_RES)];

static uint8_t getc_blocking(void)
{
    int16_t c;
    while ((c = uart_getc()) < 0) { }
    return (uint8_t)c;
}

static void send(const void *data, size_t n)
{
    while (!uart_write((const uint8_t *)data, n)) { }
}

static void send_reals(const casadi_real *v, uint8_t n)
{
    for (uint8_t i = 0; i < n; i++) send(&v[i], sizeof v[i]);   /* one at a time: any n fits the ring */
}

int main(void)
{
    uart_init(LNOC_REPLAY_BAUD);
    uint8_t overhead = cycles_init();
    memcpy(xa, anchor_x0, sizeof anchor_x0);   /* each holds one 0 when the vector is empty */
    memcpy(p, anchor_p0, sizeof anchor_p0);
    casadi_real *x = xa, *x_next = xb;
    arg[0] = in;
    arg[2] = p;
    res[0] = y;
    sei();
    const uint8_t hello[5] = {0x5A, 0x52, (uint8_t)ANCHOR_N_IN, (uint8_t)ANCHOR_N_OUT, (uint8_t)ANCHOR_N_X};
    send(hello, sizeof hello);
    for (;;) {
        while (getc_blocking() != 0xA5) { }
        uint8_t *b = (uint8_t *)in;
        for (size_t i = 0; i < ANCHOR_N_IN * sizeof(casadi_real); i++) b[i] = getc_blocking();
        arg[1] = x;
        res[1] = x_next;
        uint16_t t0 = cycles_now();
        ANCHOR_FN(arg, res, iw, w, 0);
        casadi_real *swap = x;
        x = x_next;
        x_next = swap;
        uint16_t c = cycles_since(t0, overhead);
        const uint8_t sync = 0x5A;
        send(&sync, 1);
        send_reals(y, ANCHOR_N_OUT);
        send_reals(x, ANCHOR_N_X);
        send(&c, 2);
    }
}
