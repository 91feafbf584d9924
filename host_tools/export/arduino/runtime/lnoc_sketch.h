/* The lnoc firmware's control loop for an Arduino sketch (`lnoc export arduino`; the sketch is
 * examples/<Lib>Demo/<Lib>Demo.ino).  The same generated adapter as the firmware (lnoc_io.h/.c,
 * from the model's I/O map: sensors, actuators, their limits and safe values), the same tick plan
 * (Timer2 CTC and the software divider of lnoc_codegen/tick.py, written into lnoc_io.h), the same
 * safety (a non-finite u, the adapter's faults and LNOC_OVERRUN_FAULT_N overruns in a row latch
 * and put the actuators to their safe values), the same telemetry frames and parameter writes
 * (lnoc log, lnoc tune).  What the firmware does with its own UART driver, the sketch does with
 * the core's Serial: it sends the frames this loop packs and hands it the bytes it receives.
 *
 *     setup(): Serial.begin(LNOC_SKETCH_BAUD); Serial.write(0); lnoc_sketch_begin();
 *     loop():  if (lnoc_sketch_due()) { lnoc_sketch_step(); p = lnoc_sketch_tx(room, &n);
 *              Serial.write(p, n); lnoc_sketch_end(); }
 *              while (Serial.available()) lnoc_sketch_receive(Serial.read());
 *
 * Timers: Timer2 is the tick, Timer1 the cycle counter (telemetry's cycles), Timer0 the PWM at
 * the I/O map's rate (the core's millis() and delay() count Timer0's overflows, so they run at
 * that rate's pace, not in milliseconds, unless pwm_hz is the core's 976.5625 Hz). */
#ifndef LNOC_SKETCH_H
#define LNOC_SKETCH_H
#include <stdint.h>

#include "lnoc_build.h"   /* the model's names, the telemetry period and the baud rate (generated) */

#ifdef __cplusplus
extern "C" {
#endif

#define LNOC_SKETCH_BAUD LNOC_BAUD

/* The adapter's pins and peripherals (actuators at their safe values), the controller's initial
 * state, the cycle counter and the tick: call once, after Serial.begin. */
void lnoc_sketch_begin(void);
/* 1 when a tick is waiting for its step. */
uint8_t lnoc_sketch_due(void);
/* One control period: sensors, the generated step, checks, actuators; then the telemetry frame
 * is packed if one is due (a frame period after the last, or after a parameter set was applied)
 * and no frame is still going out. */
void lnoc_sketch_step(void);
/* The next bytes of the frame going out, for Serial.write: at most `room` (what Serial's ring takes
 * without waiting) and at most a frame's share of a period (the frame spread over the frame
 * period, LNOC_SKETCH_TX_SHARE bytes a period: the core's Serial.write costs ~120 cycles a byte,
 * a whole 57-byte frame at once ~6,800, more than a 1 ms period has left after the step).
 * *n = 0: nothing to send. */
const uint8_t *lnoc_sketch_tx(uint8_t room, uint8_t *n);
/* The period's work is done: a tick from now on is not an overrun. */
void lnoc_sketch_end(void);
/* A received byte: parameter-write frames (lnoc tune) are assembled, checked (wire.c) and
 * applied between two steps, all or nothing; a frame acknowledges an applied set. */
void lnoc_sketch_receive(uint8_t byte);

#ifdef __cplusplus
}
#endif
#endif
