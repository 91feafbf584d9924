/* The control tick's interrupt and the fault latch, shared by the two control loops that run the
 * generated step: firmware/main.c and the Arduino sketch's lnoc_sketch.c
 * (host_tools/export/arduino/runtime).  Include it in that one translation unit, after config.h,
 * lnoc_io.h (the adapter and the tick plan), stats.h and telemetry.h: it defines the state the
 * loop shares with the interrupt. */
#ifndef LNOC_TICK_ISR_H
#define LNOC_TICK_ISR_H

#include <avr/interrupt.h>
#include <stdint.h>

extern struct lnoc_stats lnoc_stats;

static volatile uint8_t tick, busy;  /* tick: a period began; busy: the loop is in a period's work */
static volatile uint32_t ticks;      /* periods since start: the time base of telemetry */
static volatile uint8_t isr_faults;  /* fault bits latched by the tick interrupt */
static volatile uint8_t overrun_run; /* consecutive overruns up to the last tick; 0: on time */

/* The tick and bits of the first fault to latch (interrupts off, or in an interrupt). */
__attribute__((always_inline)) static inline void note_fault(uint32_t at, uint8_t fault)
{
    if (lnoc_stats.fault_tick == LNOC_NO_FAULT_TICK) {
        lnoc_stats.fault_tick = at;
        lnoc_stats.fault_first = fault;
    }
}

__attribute__((always_inline)) static inline void latch_in_isr(uint8_t fault)
{
    note_fault(ticks, fault);
    isr_faults |= fault;
    lnoc_io_lock();
}

/* A fault the main loop found in step `at`. */
static void latch_in_loop(uint32_t at, uint8_t fault)
{
    cli();
    note_fault(at, fault);
    sei();
}

ISR(TIMER2_COMPA_vect)
{
#if LNOC_TICK_DIVIDER > 1
    static uint16_t matches;   /* compare matches since the last tick */
    if (++matches < LNOC_TICK_DIVIDER) return;
    matches = 0;
#endif
    if (busy || tick) {
        if (lnoc_stats.overruns != 0xFFFF) lnoc_stats.overruns++;
        uint8_t run = overrun_run;
        if (run != 0xFF) overrun_run = ++run;
        if (run > lnoc_stats.overrun_run_max) lnoc_stats.overrun_run_max = run;
        if (run >= LNOC_OVERRUN_FAULT_N) latch_in_isr(LNOC_FLAG_FAULT_OVERRUN);
    } else {
        overrun_run = 0;
    }
    uint8_t io_faults = lnoc_io_tick();   /* the adapter rates its sensors' errors */
    lnoc_stats.encoder_errors = lnoc_io_encoder_errors();
    if (io_faults) latch_in_isr(io_faults);
    tick = 1;
    ticks++;
}

#endif
