/* lnoc agent firmware: one board of a PIL network on its own ATmega328P (docs/network-pil.md):
 * an agent of a consensus network, or a board with no neighbours (a chapter-6 manipulator).
 *
 * The board's one UART is its network port.  Its receive side brings, every period, a
 * sensor frame (its measured inputs sampled by the harness for the coming tick: an agent's
 * x, x', .., a manipulator's theta and r) and one frame from each neighbour; its transmit side
 * sends, every period, one frame with what it measured and the outputs it applies (the
 * harness's hub applies them to this board's plant and forwards the frame to the neighbours).
 * Timer2 ticks every h, as firmware/main.c: a tick that finds a step still running, or a tick
 * not yet taken, is an overrun.  Between ticks the loop sleeps and assembles received bytes
 * into frames.  A neighbour whose frame is lost or fails its CRC is held at its last value;
 * the loss shows as a gap in that neighbour's ticks and is counted, and the age of every
 * neighbour state used (this tick minus the tick it was measured at) is kept.  The controller
 * runs from the first tick at which the own state and every neighbour's are known; before that
 * the board sends its state with its outputs 0 (with no neighbours: from tick 0).
 *
 * Cycle counts are 32-bit: Timer1 (prescaler 1) wraps every 65,536 cycles and a manipulator's
 * step takes ~100,000, so a count is unwrapped with the coarse clock of Timer2's interrupts. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <string.h>

#include "model.h"
#include "net.h"
#include "timing.h"
#include "uart.h"

#define PERIOD_CYCLES ((uint32_t)(F_CPU * MU_(_H_SECONDS) + 0.5))

/* Exported for the harness (avr-nm); the layout is host_tools/pil/network/run.py's STATS_FORMAT
 * (AVR: no padding, little-endian). */
model_state_t lnoc_ctrl_state;
struct net_stats {
    uint32_t steps;             /* ticks taken */
    uint32_t control_steps;     /* ticks at which the controller ran */
    uint64_t cycles_sum;        /* control steps: inputs, step, frame queued */
    uint32_t cycles_min, cycles_max;
    uint32_t busy_max;          /* cycles from the tick to the end of its step, every step */
    uint16_t overruns;          /* ticks that found the loop busy or a tick pending, saturating */
    uint32_t period_cycles;
    uint32_t frames_sent;
    uint16_t tx_dropped;        /* frames the transmit ring could not take */
    uint32_t sensor_ok;         /* intact sensor frames */
    uint16_t sensor_stale;      /* control steps whose sensor frame was not for that tick */
    uint16_t rx_bad;            /* frames refused: COBS, length, version or CRC */
    uint16_t rx_foreign;        /* intact frames from an agent that is not a neighbour */
    uint16_t bad_status;        /* steps whose generated step refused an input or gave a non-finite u */
    uint16_t age_min, age_max;  /* periods between a neighbour's measurement and its use */
    uint32_t age_sum, age_n;
    uint32_t rx_ok[NET_N_NEIGHBOURS];   /* intact frames, per neighbour (ascending) */
    uint16_t lost[NET_N_NEIGHBOURS];    /* frames missing from each neighbour's tick sequence */
} net_stats;   /* zero at start (.bss); main sets the minima */

/* With no neighbours these arrays are empty (GNU C) and the loops over them run `j != 0`
 * (`j < 0` is refused by -Wtype-limits). */
static const uint8_t neighbours[NET_N_NEIGHBOURS] = NET_NEIGHBOURS;
static float nb_x[NET_N_NEIGHBOURS][NET_N_IN];
static uint16_t nb_tick[NET_N_NEIGHBOURS];
static uint8_t nb_known[NET_N_NEIGHBOURS];
static float own_x[NET_N_IN];
static uint16_t own_tick;
static uint8_t own_known;

static volatile uint8_t tick, busy;
static volatile uint32_t ticks;   /* ticks taken */
static volatile uint16_t subs;    /* Timer2 interrupts, modulo 2^16 */
static uint32_t step_tick;
static uint8_t cycle_overhead;
static net_rx_t rx;
static model_outputs_t out;

/* Timer2 cannot make every h (10 ms is 160,000 cycles): it interrupts NET_SUBTICKS times a
 * period (net_config.h; every 2 ms for h = 10 ms), and every NET_SUBTICKS-th interrupt is the tick. */
ISR(TIMER2_COMPA_vect)
{
    static uint8_t sub;
    subs++;
    if (++sub < NET_SUBTICKS) return;
    sub = 0;
    if ((busy || tick) && net_stats.overruns != 0xFFFF) net_stats.overruns++;
    tick = 1;
    ticks++;
}

/* A time stamp: Timer2's interrupts so far and Timer1's count (to the cycle, modulo 2^16), read
 * with interrupts on: an interrupt between the reads makes them read again. */
typedef struct {
    uint16_t subs;
    uint16_t t1;
} stamp_t;

static stamp_t stamp(void)
{
    stamp_t s;
    do {
        s.subs = subs;
        s.t1 = cycles_now();
    } while (s.subs != subs);
    return s;
}

/* Cycles since `a`: Timer1's difference plus the multiple of 2^16 that brings it nearest the
 * sub-ticks' count, which is within one sub-tick (32,000 cycles at h = 10 ms; build.py keeps it
 * below 2^15) of it. */
static uint32_t cycles_since32(stamp_t a)
{
    stamp_t b = stamp();
    uint32_t c = (uint32_t)(uint16_t)(b.subs - a.subs) * (uint32_t)(PERIOD_CYCLES / NET_SUBTICKS);
    uint32_t d = (c & 0xFFFF0000ul) | (uint16_t)(b.t1 - a.t1);
    if ((int32_t)(d - c) > 32768l) d -= 65536ul;
    else if ((int32_t)(c - d) > 32768l) d += 65536ul;
    return d > cycle_overhead ? d - cycle_overhead : 0;
}

static void take_neighbour(uint8_t j, const net_frame_t *f)
{
    if (nb_known[j]) {
        uint16_t gap = (uint16_t)(f->tick - nb_tick[j]);
        if (gap == 0 || gap > 0x7FFFu) return;   /* a repeat or an older frame: keep the newer */
        net_stats.lost[j] += (uint16_t)(gap - 1u);
    } else {
        net_stats.lost[j] += f->tick;   /* every agent counts its ticks from 0 */
        nb_known[j] = 1;
    }
    nb_tick[j] = f->tick;
    memcpy(nb_x[j], f->in, sizeof nb_x[j]);
    net_stats.rx_ok[j]++;
}

static void take(const net_frame_t *f)
{
    if (f->source == NET_SOURCE_SENSOR) {
        memcpy(own_x, f->in, sizeof own_x);
        own_tick = f->tick;
        own_known = 1;
        net_stats.sensor_ok++;
        return;
    }
    for (uint8_t j = 0; j != NET_N_NEIGHBOURS; j++) {
        if (neighbours[j] == f->source) {
            take_neighbour(j, f);
            return;
        }
    }
    net_stats.rx_foreign++;
}

/* Every byte received so far, through the frame decoder. */
static void drain(void)
{
    int16_t c;
    while ((c = uart_getc()) >= 0) {
        net_frame_t f;
        uint8_t r = net_rx_byte(&rx, (uint8_t)c, &f);
        if (r == NET_RX_FRAME) take(&f);
        else if (r == NET_RX_BAD && net_stats.rx_bad != 0xFFFF) net_stats.rx_bad++;
    }
}

static uint8_t all_known(void)
{
    for (uint8_t j = 0; j != NET_N_NEIGHBOURS; j++) if (!nb_known[j]) return 0;
    return own_known;
}

static void note_ages(void)
{
    for (uint8_t j = 0; j != NET_N_NEIGHBOURS; j++) {
        uint16_t age = (uint16_t)((uint16_t)step_tick - nb_tick[j]);
        if (age < net_stats.age_min) net_stats.age_min = age;
        if (age > net_stats.age_max) net_stats.age_max = age;
        net_stats.age_sum += age;
        net_stats.age_n++;
    }
}

/* One tick: the controller on the own state and the neighbours' (held when their frame did
 * not come), then this board's frame queued: what it measured and the outputs it applies. */
static void control_step(void)
{
    stamp_t t0 = stamp();
    net_frame_t f = {.source = NET_ID, .tick = (uint16_t)step_tick};
    memset(f.out, 0, sizeof f.out);
    uint8_t run = all_known();
    if (run) {
        model_inputs_t in;
        NET_FILL_INPUTS(in, own_x, nb_x);
        note_ages();
        if (own_tick != (uint16_t)step_tick) net_stats.sensor_stale++;
        unsigned status = M_(_step)(&lnoc_ctrl_state, &in, &out);
        if ((status & (MU_(_NONFINITE) | MU_(_BAD_INPUT))) && net_stats.bad_status != 0xFFFF) net_stats.bad_status++;
        NET_TAKE_OUTPUTS(f.out, out);
        net_stats.control_steps++;
    }
    memcpy(f.in, own_x, sizeof f.in);
    static uint8_t wire[NET_WIRE_MAX];
    uint8_t n = net_encode(&f, wire);
    if (own_known) {
        if (uart_write(wire, n)) net_stats.frames_sent++;
        else if (net_stats.tx_dropped != 0xFFFF) net_stats.tx_dropped++;
    }
    if (run) {
        uint32_t c = cycles_since32(t0);
        if (c < net_stats.cycles_min) net_stats.cycles_min = c;
        if (c > net_stats.cycles_max) net_stats.cycles_max = c;
        net_stats.cycles_sum += c;
    }
    net_stats.steps++;
}

int main(void)
{
    uart_init(NET_BAUD);   /* built with LNOC_UART_RX: the receive ring and its interrupt */
    cycle_overhead = cycles_init();
    M_(_init)(&lnoc_ctrl_state, &M_(_default_params));
    net_stats.period_cycles = PERIOD_CYCLES;
    net_stats.cycles_min = 0xFFFFFFFFul;
    net_stats.age_min = 0xFFFF;
    if (!tick_init(PERIOD_CYCLES / NET_SUBTICKS)) {
        for (;;) { }   /* h not reachable with Timer2; host_tools/pil/network/build.py checks this first */
    }
    set_sleep_mode(SLEEP_MODE_IDLE);
    sei();
    for (;;) {
        drain();
        cli();
        if (!tick) {
            sleep_enable();
            sei();
            sleep_cpu();   /* any interrupt wakes: a received byte or the tick */
            sleep_disable();
            continue;
        }
        tick = 0;
        busy = 1;
        step_tick = ticks - 1;   /* tick n (from 0) comes (n + 1) h after start */
        sei();
        stamp_t t_busy = stamp();
        drain();
        control_step();
        uint32_t b = cycles_since32(t_busy);
        if (b > net_stats.busy_max) net_stats.busy_max = b;
        busy = 0;
    }
}
