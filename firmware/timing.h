/* Control tick (Timer2 CTC) and cycle counter (Timer1, prescaler 1, free-running). */
#ifndef LNOC_TIMING_H
#define LNOC_TIMING_H
#include <avr/io.h>
#include <stdint.h>

/* Starts Timer1 at F_CPU; returns the cost of two back-to-back reads, to subtract. */
uint8_t cycles_init(void);
/* Starts the periodic tick of `period_cycles` CPU cycles; returns 0 if Timer2 cannot make it. */
uint8_t tick_init(uint32_t period_cycles);

static inline uint16_t cycles_now(void) { return TCNT1; }
/* Cycles since `start`, modulo 2^16: a step longer than 65,535 cycles (4.1 ms) aliases,
 * but it spans four control periods and shows as overruns.  (Testing TOV1 to saturate
 * gave false 0xFFFF readings in simavr.) */
static inline uint16_t cycles_since(uint16_t start, uint8_t overhead)
{
    uint16_t d = (uint16_t)(TCNT1 - start);
    return d > overhead ? (uint16_t)(d - overhead) : 0;
}

#endif
