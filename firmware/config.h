/* Board configuration of the lnoc firmware: Arduino UNO (ATmega328P, 16 MHz).
 *
 * Everything a user might change to match a rig is here; every value can be
 * overridden from the command line (make CFLAGS_EXTRA=-DLNOC_TELEMETRY_PERIOD_MS=20).
 * Arduino pin numbers are given in brackets for wiring.
 */
#ifndef LNOC_CONFIG_H
#define LNOC_CONFIG_H

/* The rig -- which pin reads which sensor, which drives which actuator, units, limits, safe
 * values and the PWM frequency -- is not here: it is the model's I/O map (lnoc_codegen/iomap.py),
 * from which lnoc build writes the adapter lnoc_io.h / lnoc_io.c into the generated directory. */

/* Internal pull-ups on the encoder's A/B pins: off by default, for encoders with push-pull
 * outputs or their own pull-ups (most Hall encoder boards).  simavr re-drives an input pin
 * high on every PORTD write when its pull-up is on, which would corrupt the simulated
 * encoder, so the PIL needs 0 here. */
#ifndef LNOC_ENC_PULLUPS
#define LNOC_ENC_PULLUPS 0
#endif

/* Telemetry: one frame every LNOC_TELEMETRY_PERIOD_MS control periods of 1 ms, 8N1 at LNOC_BAUD.
 * The build (lnoc build) rejects a period/baud that cannot carry the frame. */
#ifndef LNOC_TELEMETRY_PERIOD_MS
#define LNOC_TELEMETRY_PERIOD_MS 10
#endif
#ifndef LNOC_BAUD
#define LNOC_BAUD 115200UL
#endif
/* Transmit ring buffer, a power of two, holds at least two frames. */
#ifndef LNOC_TX_RING_SIZE
#define LNOC_TX_RING_SIZE 128
#endif

/* Safety (a rig with an encoder and an H-bridge): an encoder that shows no edge for
 * LNOC_STALL_MS while the bridge drives at least LNOC_STALL_FRACTION of its supply is a stuck
 * shaft or a broken encoder: the actuators go to their safe values and the fault latches. */
#ifndef LNOC_STALL_MS
#define LNOC_STALL_MS 250
#endif
#ifndef LNOC_STALL_FRACTION
#define LNOC_STALL_FRACTION (1.0f / 3.0f)   /* 4 V of 12 V */
#endif

/* Safety: LNOC_OVERRUN_FAULT_N consecutive overruns (ticks that find the previous step or
 * its telemetry still running) latch fault_overrun: the tick interrupt puts the actuators
 * to their safe values at once, even while the slow step is still running, and the controller step is
 * not run again (the loop keeps reading the sensors and sending telemetry).  1..255. */
#ifndef LNOC_OVERRUN_FAULT_N
#define LNOC_OVERRUN_FAULT_N 5
#endif

/* Safety: illegal quadrature transitions (both channels changed) at more than
 * LNOC_ENC_ERR_FAULT_N per LNOC_ENC_ERR_WINDOW_MS, or more than LNOC_ENC_ERR_FAULT_N in
 * a burst, latch the encoder fault (leaky bucket, checked every tick): actuators safe.
 * Each illegal transition can cost the count two edges (12 mrad at 1040 CPR). */
#ifndef LNOC_ENC_ERR_FAULT_N
#define LNOC_ENC_ERR_FAULT_N 8
#endif
#ifndef LNOC_ENC_ERR_WINDOW_MS
#define LNOC_ENC_ERR_WINDOW_MS 100
#endif

#endif
