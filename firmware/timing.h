/* Control tick (Timer2 CTC) and cycle counter (Timer1, prescaler 1, free-running). */
#ifndef LNOC_TIMING_H
#define LNOC_TIMING_H
#include <avr/io.h>
#include <stdint.h>

/* Starts Timer1 at F_CPU; returns the cost of two back-to-back reads, to subtract. */
uint8_t cycles_init(void);
/* Starts Timer2's compare-match interrupt every (top + 1) x prescaler cycles (clock_select
 * 1..7: prescaler 1, 8, 32, 64, 128, 256, 1024), the control firmware's plan from lnoc_io.h. */
void tick_start(uint8_t clock_select, uint8_t top);
/* Starts the periodic interrupt of `period_cycles` CPU cycles, the smallest prescaler that
 * makes it (the network boards' sub-tick); returns 0 if one Timer2 period cannot make it. */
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
