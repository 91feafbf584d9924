/* The firmware's control loop for an Arduino sketch: see lnoc_sketch.h.  firmware/main.c without
 * its UART driver, sleep and watchdog (the core owns the UART and the idle loop; behind the UNO's
 * bootloader a watchdog reset restarts the board anyway).  A frame is handed to Serial's 64-byte
 * ring a share at a time, over the frame period, and a frame that falls due while the last one
 * still goes out waits for it (frames_deferred); none is dropped. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>

#include "config.h"
#include "lnoc_io.h"   /* the adapter and the tick plan (generated from the I/O map) */
#include "lnoc_sketch.h"
#include "model.h"
#include "params.h"    /* params_stats_t: the same counters as the firmware's receiver */
#include "stats.h"
#include "telemetry.h"
#include "tick_isr.h"  /* tick, busy, ticks, the fault latch and the tick interrupt: firmware/main.c's */
#include "timing.h"
#include "wire.h"

#define PERIOD_CYCLES LNOC_TICK_PERIOD_CYCLES
_Static_assert((uint64_t)LNOC_TICK_PRESCALER * (LNOC_TICK_TOP + 1u) * LNOC_TICK_DIVIDER == LNOC_TICK_PERIOD_CYCLES,
               "the tick plan in lnoc_io.h does not make the period: export the library again");
/* A frame every this many ticks: the telemetry period in whole periods, rounded, at least one
 * (firmware/main.c's rule). */
#define TELEMETRY_EVERY_ ((LNOC_TELEMETRY_PERIOD_MS * (F_CPU / 1000UL) + PERIOD_CYCLES / 2u) / PERIOD_CYCLES)
#define TELEMETRY_EVERY ((uint16_t)(TELEMETRY_EVERY_ ? TELEMETRY_EVERY_ : 1u))

/* Exported (not static): the PIL harness reads them from RAM, as the firmware's. */
model_state_t lnoc_ctrl_state;
struct lnoc_stats lnoc_stats = {.cycles_min = 0xFFFF, .fault_tick = LNOC_NO_FAULT_TICK};
#if LNOC_N_TUNABLES
params_stats_t lnoc_params;
#define PARAM_FRAME_MAX WIRE_PARAM_FRAME_MAX(LNOC_N_TUNABLES)
static uint8_t param_frame[PARAM_FRAME_MAX];
static wire_rx_t param_rx;
static uint8_t ack_pending;
#endif

static uint32_t step_tick, next_frame;
static uint8_t flags, cycle_overhead;
static uint16_t dropped, seq;   /* dropped: 0, a frame waits for the line instead */
static model_outputs_t out;
static uint8_t frame[TELEMETRY_FRAME_MAX];

void lnoc_sketch_begin(void)
{
    cli();
    lnoc_io_init();   /* actuators at their safe values until the first valid step */
    cycle_overhead = cycles_init();
    M_(_init)(&lnoc_ctrl_state, &M_(_default_params));
    lnoc_stats.period_cycles_lo = (uint16_t)PERIOD_CYCLES;
    tick_start(LNOC_TICK_CS, LNOC_TICK_TOP);   /* the plan's, as the firmware's */
    sei();
}

uint8_t lnoc_sketch_due(void)
{
    return tick;
}

static void control_step(void)
{
    model_inputs_t in;
    uint16_t t0 = cycles_now();
    lnoc_io_read(&in);
#ifdef LNOC_OUTPUT_FIRST   /* learning every N-th step: the actuators after the output part (main.c's rule) */
    M_(_work_t) work;
    unsigned status = M_(_output)(&lnoc_ctrl_state, &in, &out, &work);
#else
    unsigned status = M_(_step)(&lnoc_ctrl_state, &in, &out);
#endif
    if (!lnoc_io_finite(&out) || (status & MU_(_NONFINITE))) {
        if (!(flags & LNOC_FLAG_FAULT_NONFINITE)) latch_in_loop(step_tick, LNOC_FLAG_FAULT_NONFINITE);
        flags |= LNOC_FLAG_FAULT_NONFINITE;
    }
    if (status & MU_(_SATURATED)) flags |= LNOC_FLAG_SATURATED;
    else flags &= (uint8_t)~LNOC_FLAG_SATURATED;
    if ((flags & LNOC_FAULTS) || isr_faults) {
        lnoc_io_lock();
        flags &= (uint8_t)~LNOC_FLAG_RUNNING;
    } else {
        lnoc_io_write(&out);   /* nothing if an interrupt locked the actuators */
        flags |= LNOC_FLAG_RUNNING;
        uint8_t f = lnoc_io_check();
        if (f) {
            latch_in_loop(step_tick, f);
            flags |= f;
            lnoc_io_lock();
        }
    }
    uint16_t c = cycles_since(t0, cycle_overhead);
    if (c > lnoc_stats.latency_max) lnoc_stats.latency_max = c;
    lnoc_stats.latency_sum += c;
#ifdef LNOC_OUTPUT_FIRST
    M_(_update)(&lnoc_ctrl_state, &in, &out, &work);
    c = cycles_since(t0, cycle_overhead);
#endif
    lnoc_stats.cycles_last = c;
    if (c < lnoc_stats.cycles_min) lnoc_stats.cycles_min = c;
    if (c > lnoc_stats.cycles_max) lnoc_stats.cycles_max = c;
    lnoc_stats.cycles_sum += c;
    lnoc_stats.steps++;
}

/* After an overrun fault the controller is not run again; sensors and telemetry go on. */
static void safe_step(void)
{
    model_inputs_t in;
    lnoc_io_read(&in);
    lnoc_io_lock();
    flags &= (uint8_t)~(LNOC_FLAG_RUNNING | LNOC_FLAG_SATURATED);
}

static uint8_t pack_telemetry(void)
{
    lnoc_telemetry_sample_t t;
    uint8_t f = flags | isr_faults;
    if (f & LNOC_FAULTS) f &= (uint8_t)~LNOC_FLAG_RUNNING;
    t.tick = step_tick;
    lnoc_io_sample(&t, &out, (f & LNOC_FAULTS) != 0);
#define TELEMETRY_COPY_(field) t.field = lnoc_ctrl_state.field;
    MU_(_ESTIMATES)(TELEMETRY_COPY_)
#undef TELEMETRY_COPY_
    t.cycles_last = lnoc_stats.cycles_last;
    t.cycles_max = lnoc_stats.cycles_max;
    t.overruns = lnoc_stats.overruns;
    t.dropped_frames = dropped;
#if LNOC_N_TUNABLES
    t.param_rev = lnoc_params.revision;
    t.param_req = lnoc_params.last_request;
    t.param_rej_crc = lnoc_params.rejected[PARAM_REJ_CRC];
    t.param_rej_frame = lnoc_params.rejected[PARAM_REJ_FRAME];
    t.param_rej_schema = lnoc_params.rejected[PARAM_REJ_SCHEMA];
    t.param_rej_field = lnoc_params.rejected[PARAM_REJ_FIELD];
    t.param_rej_value = lnoc_params.rejected[PARAM_REJ_VALUE];
    t.param_rej_overflow = lnoc_params.rejected[PARAM_REJ_OVERFLOW];
#endif
    t.flags = f;
    return (uint8_t)TLM_(_pack)(&t, seq++, frame, TELEMETRY_FRAME_MAX);
}

static uint16_t t_busy;   /* the cycle counter when the period's work began */
/* The frame going out: tx_len bytes, tx_sent of them handed to Serial so far. */
#define TX_SHARE_ ((TELEMETRY_FRAME_MAX + TELEMETRY_EVERY - 1u) / TELEMETRY_EVERY + 1u)
#define LNOC_SKETCH_TX_SHARE ((uint8_t)(TX_SHARE_ < TELEMETRY_FRAME_MAX ? TX_SHARE_ : TELEMETRY_FRAME_MAX))
static uint8_t tx_len, tx_sent;

void lnoc_sketch_step(void)
{
    cli();
    tick = 0;
    busy = 1;
    step_tick = ticks - 1;   /* tick n (counted from 0) comes at (n + 1) h after start */
    sei();
    t_busy = cycles_now();
    if (isr_faults & LNOC_FLAG_FAULT_OVERRUN) safe_step();
    else control_step();
    lnoc_stats.faults = (uint8_t)((flags | isr_faults) & LNOC_FAULTS);
    if (tx_sent < tx_len) {   /* the last frame is still going out: a due frame waits for it */
        if ((int32_t)(step_tick - next_frame) >= 0 && lnoc_stats.frames_deferred != 0xFFFF)
            lnoc_stats.frames_deferred++;
        return;
    }
    uint8_t due = (int32_t)(step_tick - next_frame) >= 0;
#if LNOC_N_TUNABLES
    if (ack_pending) due = 1;   /* a parameter set's acknowledgement */
#endif
    if (!due) return;
    next_frame = step_tick + TELEMETRY_EVERY;   /* frames stay at least a frame period apart */
#if LNOC_N_TUNABLES
    ack_pending = 0;
#endif
    uint16_t t_tlm = cycles_now();
    tx_len = pack_telemetry();
    tx_sent = 0;
    uint16_t c = cycles_since(t_tlm, cycle_overhead);
    if (c > lnoc_stats.frame_cycles_max) lnoc_stats.frame_cycles_max = c;
}

const uint8_t *lnoc_sketch_tx(uint8_t room, uint8_t *n)
{
    uint8_t left = (uint8_t)(tx_len - tx_sent), k = LNOC_SKETCH_TX_SHARE;
    if (k > left) k = left;
    if (k > room) k = room;
    const uint8_t *p = frame + tx_sent;
    tx_sent = (uint8_t)(tx_sent + k);
    *n = k;
    return p;
}

void lnoc_sketch_end(void)
{
    uint16_t b = cycles_since(t_busy, cycle_overhead);
    if (b > lnoc_stats.busy_max) lnoc_stats.busy_max = b;
    busy = 0;
}

#if LNOC_N_TUNABLES
static void refuse(uint8_t reason)
{
    if (lnoc_params.rejected[reason] != 0xFFFFu) lnoc_params.rejected[reason]++;
}
#endif

void lnoc_sketch_receive(uint8_t byte)
{
#if LNOC_N_TUNABLES
    uint8_t n = 0;
    uint8_t got = wire_rx_byte(&param_rx, param_frame, (uint8_t)PARAM_FRAME_MAX, byte, &n);
    if (got == WIRE_RX_NONE) return;
    if (got == WIRE_RX_OVERFLOW) {
        refuse(PARAM_REJ_OVERFLOW);
        return;
    }
    M_(_tunables_t) t;
    M_(_get_tunables)(&lnoc_ctrl_state, &t);
    uint8_t request = 0;
    uint8_t verdict = wire_param_take(param_frame, n, (uint16_t)TLMU_(_SCHEMA_ID), LNOC_N_TUNABLES, (uint8_t *)&t,
                                      &request);
    if (verdict == WIRE_PARAM_OK && M_(_tune)(&lnoc_ctrl_state, &t) != 0u) verdict = PARAM_REJ_VALUE;
    if (verdict != WIRE_PARAM_OK) {
        refuse(verdict);
        return;
    }
    lnoc_params.revision++;
    lnoc_params.last_request = request;
    lnoc_params.applied_tick = step_tick;
    ack_pending = 1;
#else
    (void)byte;   /* no tunables: nothing to write */
#endif
}
