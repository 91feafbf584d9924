/* Replay build: the generated step driven by recorded inputs over the UART.
 *
 * On start it sends a hello  5A 52 n_in n_out state_bytes  (counts of LNOC_REAL fields).  Then,
 * per step, the host sends  A5 + n_in little-endian floats  and receives
 * 5A + n_out floats + status (1 byte) + cycles of the step (2 bytes, little-endian)
 * + the raw state struct after the step (its layout is the generated header's).
 * Fields are in the order of the generated structs (all LNOC_REAL by the contract).
 * The bench build also appends, per block id 0..LNOC_BENCH_BLOCKS-1, the cycles
 * spent from that block's hook to the next one (2 bytes each). */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>

#include "model.h"
#include "timing.h"
#include "uart.h"
#ifdef LNOC_BENCH
#include "bench_hook.h"
#endif

/* 1 Mbaud: 16 MHz divides it exactly (U2X, UBRR 1), and the replay is not the rig's link. */
#ifndef LNOC_REPLAY_BAUD
#define LNOC_REPLAY_BAUD 1000000UL
#endif

#define N_IN (sizeof(model_inputs_t) / sizeof(LNOC_REAL))
#define N_OUT (sizeof(model_outputs_t) / sizeof(LNOC_REAL))
typedef char inputs_are_reals[(sizeof(model_inputs_t) % sizeof(LNOC_REAL)) == 0 ? 1 : -1];
typedef char outputs_are_reals[(sizeof(model_outputs_t) % sizeof(LNOC_REAL)) == 0 ? 1 : -1];

model_state_t lnoc_ctrl_state;

static uint8_t getc_blocking(void)
{
    int16_t c;
    while ((c = uart_getc()) < 0) { }
    return (uint8_t)c;
}

static void send(const void *p, size_t n)
{
    while (!uart_write((const uint8_t *)p, n)) { }   /* replay may wait: no control loop here */
}

int main(void)
{
    static model_inputs_t in;
    static model_outputs_t out;
    uart_init(LNOC_REPLAY_BAUD);
    uint8_t overhead = cycles_init();
    M_(_init)(&lnoc_ctrl_state, &M_(_default_params));
    sei();
    const uint8_t hello[5] = {0x5A, 0x52, (uint8_t)N_IN, (uint8_t)N_OUT, (uint8_t)sizeof(model_state_t)};
    send(hello, sizeof hello);
    for (;;) {
        while (getc_blocking() != 0xA5) { }
        uint8_t *p = (uint8_t *)&in;
        for (size_t i = 0; i < sizeof in; i++) p[i] = getc_blocking();
#ifdef LNOC_BENCH
        bench_begin();
#endif
        uint16_t t0 = cycles_now();
        uint8_t status = (uint8_t)M_(_step)(&lnoc_ctrl_state, &in, &out);
        uint16_t c = cycles_since(t0, overhead);
        const uint8_t sync = 0x5A;
        send(&sync, 1);
        send(&out, sizeof out);
        send(&status, 1);
        send(&c, 2);
        send(&lnoc_ctrl_state, sizeof lnoc_ctrl_state);
#ifdef LNOC_BENCH
        send(lnoc_bench_cycles, sizeof lnoc_bench_cycles);
#endif
    }
}
