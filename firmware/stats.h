/* The runtime's counters, read by the host from RAM after a PIL run (avr-nm finds the symbol
 * lnoc_stats; host_tools/pil/run.py's parse_stats reads this layout: AVR, no padding,
 * little-endian).  One definition for the firmware (main.c) and the Arduino sketch's runtime
 * (host_tools/export/arduino/runtime/lnoc_sketch.c), so that the two cannot drift. */
#ifndef LNOC_STATS_H
#define LNOC_STATS_H
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

struct lnoc_stats {
    uint32_t steps;             /* controller steps run */
    uint64_t cycles_sum;        /* 64-bit: 32 bits wrap after ~10 min at 7,300 cycles a step */
    uint16_t cycles_min, cycles_max, cycles_last;
    uint16_t overruns;          /* ticks that found the loop busy or a tick pending, saturating */
    uint16_t period_cycles_lo;  /* low 16 bits of the period, a sanity check for the host */
    uint16_t busy_max;          /* cycles from tick to the end of the step's telemetry: must stay < period */
    uint16_t latency_max;       /* cycles from the sensor read to the actuator write (input-to-actuation delay) */
    uint64_t latency_sum;
    uint16_t encoder_errors;    /* the adapter's: illegal quadrature transitions since boot, wraps (0: no encoder) */
    uint8_t overrun_run_max;    /* longest run of consecutive overruns */
    uint8_t faults;             /* latched faults: the LNOC_FAULTS bits of the telemetry flags */
    uint8_t wdt_resets;         /* watchdog resets since power-on (kept in .noinit across them) */
    uint16_t frames_deferred;   /* telemetry frames sent a period late so as not to overrun, saturating */
    uint16_t frame_cycles_max;  /* the longest telemetry frame (packing and queueing), cycles */
    uint32_t fault_tick;        /* the tick at which the first fault latched (0xFFFFFFFF: none) */
    uint8_t fault_first;        /* the fault bits that latched at that tick */
};

#define LNOC_NO_FAULT_TICK 0xFFFFFFFFul   /* fault_tick before any fault */

#ifdef __cplusplus
}
#endif
#endif
