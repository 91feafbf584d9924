/* lnoc firmware: the generated controller in a fixed-rate loop on the ATmega328P.
 *
 * Timer2 interrupts every h and sets `tick`; the main loop sleeps until then and runs
 * one step: read the encoder, run the generated step, check the result, drive the
 * motor.  A tick that arrives while a step (or its telemetry) still runs is an
 * overrun: counted, and the next step starts at once.  Telemetry frames are queued
 * every LNOC_TELEMETRY_PERIOD_MS into the UART ring and never wait for it. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <string.h>

#include "config.h"
#include "drive.h"
#include "encoder.h"
#include "model.h"
#include "telemetry.h"
#include "timing.h"
#include "uart.h"

#define PERIOD_CYCLES ((uint32_t)(F_CPU * MU_(_H_SECONDS) + 0.5))
#define TELEMETRY_EVERY ((uint16_t)(LNOC_TELEMETRY_PERIOD_MS * 1e-3 / MU_(_H_SECONDS) + 0.5))
#define COUNTS_TO_RAD (6.28318530718f / (float)LNOC_ENCODER_CPR)
#define U_LIMIT ((MU_(_U_MAX)) > 0 ? (float)(MU_(_U_MAX)) : LNOC_V_SUPPLY)

/* Exported (not static) so the PIL harness can find them with avr-nm. */
model_state_t lnoc_ctrl_state;
struct lnoc_stats {
    uint32_t steps;
    uint32_t cycles_sum;
    uint16_t cycles_min, cycles_max, cycles_last;
    uint16_t overruns;
    uint16_t period_cycles_lo;  /* low 16 bits of the period, a sanity check for the host */
    uint16_t busy_max;          /* cycles from tick to the end of the step's telemetry: must stay < period */
    uint16_t latency_max;       /* cycles from the encoder read to the PWM write (input-to-actuation delay) */
    uint32_t latency_sum;
} lnoc_stats = {0, 0, 0xFFFF, 0, 0, 0, 0, 0, 0, 0};

static volatile uint8_t tick, busy;
static volatile uint32_t ticks;      /* periods since start: the time base of telemetry */
static uint32_t step_tick;           /* `ticks` when the current step began */
static uint8_t flags, reset_flags;
static uint8_t cycle_overhead;
static uint16_t dropped;

ISR(TIMER2_COMPA_vect)
{
    if ((busy || tick) && lnoc_stats.overruns != 0xFFFF) lnoc_stats.overruns++;
    tick = 1;
    ticks++;
}

static void wait_tick(void)
{
    cli();
    while (!tick) {
        sleep_enable();
        sei();
        sleep_cpu();   /* the instruction after sei always runs: no lost wake-up */
        sleep_disable();
        cli();
    }
    tick = 0;
    busy = 1;
    step_tick = ticks - 1;   /* tick n (counted from 0) comes at (n + 1) h after start */
    sei();
}

static uint8_t is_finite(float x)
{
    uint32_t bits;
    memcpy(&bits, &x, sizeof bits);
    return ((bits >> 23) & 0xFFu) != 0xFFu;
}

/* Stuck shaft or dead encoder: drive above LNOC_STALL_VOLTS, no edge for LNOC_STALL_MS.
 * Compared on the PWM value, an integer, to keep float work off the step. */
#define STALL_PWM ((uint8_t)(255.0f * LNOC_STALL_VOLTS / LNOC_V_SUPPLY))
#define STALL_STEPS ((uint16_t)(LNOC_STALL_MS * 1e-3 / MU_(_H_SECONDS) + 0.5))
static uint8_t stalled(void)
{
    static uint16_t last_edges, quiet_steps;
    uint16_t edges = encoder_edges();
    if (drive_pwm_value() < STALL_PWM || edges != last_edges) quiet_steps = 0;
    else if (quiet_steps < 0xFFFF) quiet_steps++;
    last_edges = edges;
    return quiet_steps >= STALL_STEPS;
}

static model_outputs_t out;
static float theta, u_applied;

static void control_step(void)
{
    uart_tx_pause();
    uint16_t t0 = cycles_now();

    model_inputs_t in;
    theta = (float)encoder_count() * COUNTS_TO_RAD;
    in.theta = theta;
    /* One call.  The generated <model>_output / <model>_update pair would write the PWM
     * before the learning (input-to-actuation delay ~0.3 ms instead of 0.46 ms on
     * dc_motor) but costs ~260 cycles a step more; against the 8,000-cycle budget the
     * single step wins, and the SIL models the 0.46 ms (LnocModel.sil_latency). */
    unsigned status = M_(_step)(&lnoc_ctrl_state, &in, &out);

    if (!is_finite(out.u) || (status & MU_(_NONFINITE))) flags |= TLM_FLAG_FAULT_NONFINITE;
    if (status & MU_(_SATURATED)) flags |= TLM_FLAG_SATURATED;
    else flags &= (uint8_t)~TLM_FLAG_SATURATED;
    if (flags & (TLM_FLAG_FAULT_NONFINITE | TLM_FLAG_FAULT_STALL)) {
        drive_off();
        u_applied = 0.0f;
        flags &= (uint8_t)~TLM_FLAG_RUNNING;
    } else {
        u_applied = drive_apply(out.u, U_LIMIT);
        flags |= TLM_FLAG_RUNNING;
        if (stalled()) flags |= TLM_FLAG_FAULT_STALL;
    }
    /* the PWM is written last, so the input-to-actuation delay is the step itself */
    uint16_t c = cycles_since(t0, cycle_overhead);
    if (c > lnoc_stats.latency_max) lnoc_stats.latency_max = c;
    lnoc_stats.latency_sum += c;
    lnoc_stats.cycles_last = c;
    if (c < lnoc_stats.cycles_min) lnoc_stats.cycles_min = c;
    if (c > lnoc_stats.cycles_max) lnoc_stats.cycles_max = c;
    lnoc_stats.cycles_sum += c;
    lnoc_stats.steps++;
}

static void send_telemetry(void)
{
    static uint16_t seq;
    static uint8_t frame[TELEMETRY_FRAME_MAX];
    telemetry_sample_t s;
    s.seq = seq++;
    s.tick = step_tick;
    s.theta = theta;
    s.theta_d = out.ref0;
    s.omega_e = out.dy1;
    s.u = u_applied;
    uint8_t i = 0;
#define TELEMETRY_COPY_(field) s.estimates[i++] = lnoc_ctrl_state.field;
    MU_(_ESTIMATES)(TELEMETRY_COPY_)
#undef TELEMETRY_COPY_
    (void)i;
    s.cycles_last = lnoc_stats.cycles_last;
    s.cycles_max = lnoc_stats.cycles_max;
    s.overruns = lnoc_stats.overruns;
    s.dropped = dropped;
    if (encoder_errors()) flags |= TLM_FLAG_ENCODER_ERROR;
    s.flags = flags;
    size_t n = telemetry_pack(&s, frame);
    if (!uart_write(frame, n)) {
        if (dropped != 0xFFFF) dropped++;
        flags |= TLM_FLAG_TX_DROPPED;
    }
}

int main(void)
{
    /* After a watchdog reset the watchdog stays on (16 ms): the start-up code before
     * main takes well under that, so switching it off first thing here is soon enough. */
    reset_flags = MCUSR;
    MCUSR = 0;
    wdt_disable();
    if (reset_flags & _BV(WDRF)) flags |= TLM_FLAG_WDT_RESET;
    drive_init();   /* motor off until the first valid step */
    encoder_init();
    uart_init(LNOC_BAUD);
    cycle_overhead = cycles_init();
    M_(_init)(&lnoc_ctrl_state, &M_(_default_params));
    lnoc_stats.period_cycles_lo = (uint16_t)PERIOD_CYCLES;
    if (!tick_init(PERIOD_CYCLES)) {
        for (;;) { }   /* h not reachable with Timer2; lnoc build checks this first */
    }
    /* A COBS delimiter first, so that the receiver can take the very first frame. */
    static const uint8_t delimiter = 0;
    uart_write(&delimiter, 1);
    set_sleep_mode(SLEEP_MODE_IDLE);
    wdt_enable(WDTO_30MS);
    sei();

    uint16_t until_telemetry = 1;
    for (;;) {
        wait_tick();
        uint16_t t_busy = cycles_now();
        wdt_reset();
        control_step();
        uart_tx_resume();
        if (--until_telemetry == 0) {
            until_telemetry = TELEMETRY_EVERY;
            send_telemetry();
        }
        uint16_t b = cycles_since(t_busy, cycle_overhead);
        if (b > lnoc_stats.busy_max) lnoc_stats.busy_max = b;
        busy = 0;
    }
}
