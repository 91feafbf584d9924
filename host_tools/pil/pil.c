/* lnoc PIL harness: the unmodified firmware ELF on a simulated ATmega328P (simavr)
 * against the model's own plant (pil_plant.c, written per model by host_tools/pil/plant.py:
 * the sympy plant as C, or a registered plant such as the reference DC motor, motor.c).
 *
 * Every MOTOR_STEP_CYCLES (160 cycles = 10 us) a cycle timer reads the actuators the I/O
 * map declares (Timer0's OCR0A/OCR0B while COM0x1 is set, else the PWM pin; H-bridge
 * direction pins), integrates the plant one RK4 step with those values held, and drives
 * the sensors: an encoder's A/B pins move by at most one quadrature transition toward its
 * count, an analog sensor's voltage goes to its ADC channel's input IRQ (millivolts), a
 * digital sensor's level to its pin.  UART0 bytes go to a file.
 * No wall-clock sleeping: the sleep callback is replaced and the UART's poll-sleep
 * flag cleared, so a run is deterministic and faster than real time.
 *
 *   pil --elf FW.elf --seconds S [--uart OUT.bin] [--plant OUT.bin] [--period-cycles N]
 *       [--stuck T] [--noise T,DUR,SEED] [--nan T,ADDR] [--dump ADDR,LEN]...
 *   pil --elf REPLAY.elf --replay REQUESTS.bin --resp-len N --uart OUT.bin
 *   pil --openloop   (stdin: per 1 ms line one value per actuator, PWM-quantised as the firmware's
 *                    H-bridge / unipolar output would; stdout: t x... [count of an encoder input 0])
 *   ... --rx FILE    bytes for UART0's receiver, a line "T HEX" each: from T seconds on (in
 *                    order), at most 32 bytes a millisecond (simavr's input FIFO holds 64)
 *   ... --rx-noise T0,T1,LEN,SEED,CYCLES   from T0 to T1 seconds, UART0's receiver gets a byte every
 *                    CYCLES cycles (the line's rate): LEN pseudo-random bytes (seeded), then 0x00, over
 *                    and over; the summary's "rx_noise" counts the bytes and the delimited frames the
 *                    receiver got, the bytes sent while it was off, and how often simavr's 64-byte input
 *                    FIFO was full (a byte then lost: must stay 0 for the counts to be exact)
 *   ... --isr-stats  per interrupt vector, the cycles from its dispatch to its reti (count, min,
 *                    max, sum: "isr" in the summary), for host_tools/pil/costs.py
 *   ... --pty LINK   UART0 output also to a pseudo-terminal whose slave LINK symlinks to;
 *                    what a program writes to LINK reaches UART0's receiver (as --rx);
 *                    waits for a reader to open LINK, then runs paced to real time and
 *                    closes the pty at the end (a serial logger sees the device go away).
 *   pil --boot BOOT.bin --boot-start ADDR --pty LINK|- [--flash-file APP.bin] [--mcu NAME] [--seconds S]
 *                    the virtual UNO (`lnoc board`, "The virtual UNO" below): no --elf; the
 *                    bootloader's bytes at ADDR (the boot section, BOOTRST: every reset starts
 *                    there), the application from APP.bin (else blank) and written back to it,
 *                    UART0 on the pty as the UNO's USB bridge; runs paced to real time until
 *                    SIGINT/SIGTERM (or S simulated seconds), prints {"ready": ...} on stdout once
 *                    the port exists and its summary {"board": ...} at the end.
 *
 * The plant log has one row per control period of the firmware (N cycles, default
 * 16000), from its first tick: Timer2's start is seen when TCCR2B gets a clock.  A row is
 * t, y[ny], x[nx], applied[nu], PWM value[nu] (doubles); the summary gives nx, ny, nu.
 * A reset of the MCU (the watchdog's) does not stop the plant: simavr's reset drops every
 * cycle timer and zeroes the I/O registers, so a hook on it re-arms the motor timer on its
 * 10 us grid and puts the sensor pins' levels back into the PIN registers.  The plant log goes on in
 * the harness's time; the summary lists the cycle of every reset ("resets") and of every
 * start of Timer2 ("timer_starts"; the firmware's tick k after start i comes at
 * timer_starts[i] + (k + 1) periods).
 * Addresses are data-space addresses (avr-nm value minus 0x800000).
 * The summary (simulated cycles, wall seconds, dumps) is one JSON object on stdout. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <termios.h>
#include <unistd.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <avr_adc.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_interrupts.h>
#include <sim_elf.h>
#include <sim_irq.h>

#include "pil_plant.h"

#define F_CPU 16000000UL
#define MOTOR_STEP_CYCLES 160
#define MOTOR_DT (MOTOR_STEP_CYCLES / (double)F_CPU)
#define CYCLES_PER_MS (F_CPU / 1000)

/* ATmega328P data-space addresses (I/O address + 0x20); the peripherals' own are in pil_plant.c. */
#define ADDR_PIND 0x29
#define ADDR_TCCR0A 0x44
#define ADDR_TCCR2B 0xB1   /* Timer2 clock select: the firmware's control tick starts */
#define ADDR_MCUSR 0x54    /* reset flags: PORF 0, EXTRF 1 (BORF 2, WDRF 3: simavr's watchdog sets it) */
#define PORF_BIT 0
#define EXTRF_BIT 1
#define ADDR_UCSR0B 0xC1
#define RXEN0_BIT 4
#define ENC_A_PIN 2 /* PD2 = INT0: every encoder is on D2/D3 */
#define ENC_B_PIN 3 /* PD3 */
#define MAX_X 64
#define MAX_IO 16

#define MAX_DUMPS 8
#define MAX_EVENTS 64   /* resets and Timer2 starts listed in the summary */
#define HELLO_BYTES 5   /* replay build: 5A 52 n_in n_out state_bytes */

static struct {
    avr_t *avr;
    double x[MAX_X], applied[MAX_IO], value[MAX_IO], truth[MAX_IO];
    int enc;                     /* index of the encoder input, or -1 */
    int level[MAX_IO];           /* digital inputs: the level driven (-1: none yet) */
    uint32_t mv[MAX_IO];         /* analog inputs: the millivolts last raised */
    avr_irq_t *irq_in[MAX_IO];
    long driven_count;           /* count the A/B pins currently encode */
    int pin_a, pin_b, in_burst;
    avr_cycle_count_t tick0, next_log;   /* cycle Timer2 was started at, next plant row */
    avr_cycle_count_t next_motor;        /* cycle of the next motor step */
    int timer_on;                        /* Timer2 has a clock (as last seen) */
    unsigned n_resets, n_starts;
    avr_cycle_count_t resets[MAX_EVENTS], starts[MAX_EVENTS];
    void (*mcu_reset)(avr_t *avr);
    unsigned long logged, period_cycles;
    avr_irq_t *irq_a, *irq_b, *irq_uart_in;
    FILE *uart_out, *plant_out;
    double stuck_t, noise_t, noise_dur, nan_t;
    uint32_t noise_seed;
    unsigned nan_addr;
    int nan_done;
    uint64_t uart_bytes;
    /* replay */
    uint8_t *req;
    size_t req_len_total, req_pos, req_len, resp_len, resp_got, hello_got;
    size_t requests_sent, responses;
    int replay, replay_ready;
    int pty;                     /* master fd of --pty, or -1 */
    /* UART0 receive side: scheduled (--rx) and from the pty, through one queue */
    double *rx_t;
    uint8_t **rx_bytes;
    size_t *rx_n, rx_count, rx_next;
    uint8_t rx_q[4096];
    size_t rx_q_head, rx_q_tail;
    uint64_t rx_injected;
    /* --rx-noise */
    double rxn_t0, rxn_t1;
    unsigned rxn_len, rxn_pos;
    uint32_t rxn_state;
    avr_cycle_count_t rxn_cycles;
    uint64_t rxn_bytes, rxn_frames, rxn_seg, rxn_unheard, rxn_fifo_full;
    /* --isr-stats: per vector, cycles from dispatch to reti */
    int isr_stats;
    int isr_vector;                      /* running (no nesting: the firmware's ISRs keep I clear) */
    avr_cycle_count_t isr_start;
    uint64_t isr_n[64], isr_sum[64];
    uint32_t isr_min[64], isr_max[64];
} g;

static void fail(const char *what)
{
    fprintf(stderr, "pil: %s\n", what);
    exit(3);
}

/* LPM with Z at or past 0x8000: the ATmega328P ignores Z's top bit (the address wraps into its
 * 32 KiB), while simavr 1.6 reads past its 32 KiB flash array -- which ended this process with a
 * SIGSEGV when a firmware whose static RAM a received frame had overwritten (params.c's old 8-bit
 * COBS bound) read a table through a garbage index.  With the flash mirrored into a 64 KiB array
 * every 16-bit Z reads what the chip would, and a corrupted firmware is seen running, not crashing
 * the harness.  (The firmware never writes its flash: no SPM to keep the mirror in step with.) */
static void mirror_flash(avr_t *avr)
{
    uint32_t size = avr->flashend + 1u;
    if (size >= 0x10000u) return;
    uint8_t *f = realloc(avr->flash, 0x10000u);
    if (!f) fail("out of memory");
    for (uint32_t a = size; a < 0x10000u; a++) f[a] = f[a % size];
    avr->flash = f;
}

/* The global "running" IRQ: the vector number on dispatch, 0 (or the interrupted one) on reti. */
static void isr_running(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (g.isr_vector > 0 && g.isr_vector < 64 && (int)value != g.isr_vector) {
        uint32_t c = (uint32_t)(g.avr->cycle - g.isr_start);
        int v = g.isr_vector;
        if (!g.isr_n[v] || c < g.isr_min[v]) g.isr_min[v] = c;
        if (c > g.isr_max[v]) g.isr_max[v] = c;
        g.isr_n[v]++;
        g.isr_sum[v] += c;
    }
    g.isr_vector = (int)value;
    g.isr_start = g.avr->cycle;
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

static void set_pins(int a, int b)
{
    if (a != g.pin_a) { g.pin_a = a; avr_raise_irq(g.irq_a, (uint32_t)a); }
    if (b != g.pin_b) { g.pin_b = b; avr_raise_irq(g.irq_b, (uint32_t)b); }
}

/* Forward rotation: AB = 00, 10, 11, 01 for count mod 4 = 0, 1, 2, 3. */
static void drive_count(long c)
{
    static const int gray_a[4] = {0, 1, 1, 0}, gray_b[4] = {0, 0, 1, 1};
    int q = (int)(((c % 4) + 4) % 4);
    set_pins(gray_a[q], gray_b[q]);
}

static long encoder_target(void)
{
    const pil_input_t *e = &pil_inputs[g.enc];
    return (long)floor((g.truth[g.enc] - e->offset) * e->a / e->b);
}

static uint32_t lcg(void)
{
    g.noise_seed = g.noise_seed * 1664525u + 1013904223u;
    return g.noise_seed >> 8;
}

/* Each actuator as the plant sees it: PWM value 0..255 (and an H-bridge's sign) -> applied. */
static void read_actuators(void)
{
    const uint8_t *d = g.avr->data;
    for (int k = 0; k < pil_nu; k++) {
        const pil_output_t *o = &pil_outputs[k];
        int value = ((d[ADDR_TCCR0A] >> o->com_bit) & 1) ? d[o->ocr] : (((d[o->pwm_port] >> o->pwm_bit) & 1) ? 255 : 0);
        g.value[k] = value;
        if (o->kind == PIL_HBRIDGE) {
            int dir1 = (d[o->dir1_port] >> o->dir1_bit) & 1, dir2 = (d[o->dir2_port] >> o->dir2_bit) & 1;
            int sign = dir1 == dir2 ? 0 : (dir1 ? 1 : -1);
            g.applied[k] = sign * o->full * value / 255.0;
        } else {
            g.applied[k] = o->full * value / 255.0;
        }
    }
}

/* The analog and digital sensors from the plant's truth (the encoder moves in plant_tick). */
static void drive_sensors(void)
{
    for (int i = 0; i < pil_ns; i++) {
        const pil_input_t *in = &pil_inputs[i];
        if (in->kind == PIL_ANALOG) {
            /* The code silicon gives, floor(1024 V / Vref) up to 1023, raised as the millivolts for
             * which simavr 1.6's floor(1023 mV / Vref_mV) is that code (it scales by 1023). */
            double volts = (g.truth[i] - in->offset) / in->a;
            double c = volts != volts || volts <= 0.0 ? 0.0 : floor(volts / in->b * 1024.0);
            uint32_t code = c > 1023.0 ? 1023u : (uint32_t)c;
            uint32_t mv = (uint32_t)ceil(code * (in->b * 1000.0) / 1023.0);
            if (mv != g.mv[i]) { g.mv[i] = mv; avr_raise_irq(g.irq_in[i], mv); }
        } else if (in->kind == PIL_DIGITAL) {
            int level = g.truth[i] >= 0.5 * (in->low + in->high);
            if (level != g.level[i]) { g.level[i] = level; avr_raise_irq(g.irq_in[i], (uint32_t)level); }
        }
    }
}

static avr_cycle_count_t plant_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    double t = when / (double)F_CPU;
    read_actuators();
    /* The plant log follows the firmware's clock: row j is the first 10 us grid point at
     * or after tick j, i.e. (j + 1) periods after Timer2 started. */
    int timer_on = (avr->data[ADDR_TCCR2B] & 7) != 0;
    if (timer_on && !g.timer_on && g.n_starts < MAX_EVENTS) g.starts[g.n_starts++] = when;
    g.timer_on = timer_on;
    if (!g.tick0 && timer_on) {
        g.tick0 = when;
        g.next_log = when + g.period_cycles;
    }
    if (g.plant_out && g.tick0 && when >= g.next_log) {
        double y[MAX_IO];
        pil_plant_output(g.x, y);
        fwrite(&t, sizeof t, 1, g.plant_out);
        fwrite(y, sizeof(double), (size_t)pil_ny, g.plant_out);
        fwrite(g.x, sizeof(double), (size_t)pil_nx, g.plant_out);
        fwrite(g.applied, sizeof(double), (size_t)pil_nu, g.plant_out);
        fwrite(g.value, sizeof(double), (size_t)pil_nu, g.plant_out);
        g.next_log = g.tick0 + (++g.logged + 1) * (avr_cycle_count_t)g.period_cycles;
    }
    pil_plant_advance(g.x, g.applied, MOTOR_DT);
    pil_plant_truth(g.x, g.truth);
    drive_sensors();

    int in_noise = t >= g.noise_t && t < g.noise_t + g.noise_dur;
    if (g.enc < 0) {
        /* no encoder: nothing to move */
    } else if (in_noise) {
        uint32_t r = lcg();
        if ((r & 3u) == 0) {            /* an edge on one or both channels, 1 in 4 steps */
            int which = (int)((r >> 2) % 3u);
            set_pins(which != 1 ? !g.pin_a : g.pin_a, which != 0 ? !g.pin_b : g.pin_b);
        }
        g.in_burst = 1;
    } else if (t < g.stuck_t) {
        long target = encoder_target();
        if (g.in_burst) {                 /* burst over: the pins show the true position again */
            g.in_burst = 0;
            g.driven_count = target;
            drive_count(target);
        } else if (target != g.driven_count) {
            g.driven_count += target > g.driven_count ? 1 : -1;   /* one transition per step */
            drive_count(g.driven_count);
        }
    }
    /* Between two steps (the core asleep), as RAM corruption would strike, so that the
     * step in progress cannot overwrite the NaN with its own update. */
    if (!g.nan_done && t >= g.nan_t && avr->state == cpu_Sleeping) {
        static const uint8_t nan_le[4] = {0x00, 0x00, 0xC0, 0x7F};
        memcpy(avr->data + g.nan_addr, nan_le, 4);
        g.nan_done = 1;
    }
    g.next_motor = when + MOTOR_STEP_CYCLES;
    return g.next_motor;
}

static void rx_noise_arm(avr_t *avr);

/* --- The virtual UNO (--boot) ------------------------------------------------------------------
 * The chip with the UNO's bootloader in its boot section (BOOTRST: every reset starts there) and
 * UART0 on a pty in the place of the board's USB-serial bridge (the ATmega16U2).
 *
 * A USB-connected UNO resets when the host opens its port: opening a tty raises DTR, the 16U2
 * pulls its DTR output low, and a 100 nF capacitor turns that edge into a pulse on RESET (an
 * external reset: EXTRF in MCUSR).  optiboot then waits for avrdude (STK500v1, 115200 baud) for
 * about a second of its watchdog, and otherwise starts the application through a watchdog reset,
 * after which it jumps to 0 at once (no EXTRF); after an upload it does the same.
 * A pty has no DTR: the TIOCMSET that avrdude and pyserial send to the slave fails (ENOTTY) and
 * nothing of it reaches the master.  What the master sees is whether any process holds the slave
 * open: poll() reports POLLHUP while none does (once it has been opened and closed, as pty_open
 * does).  So the board takes POLLHUP going away -- the port's first open -- as DTR falling and
 * resets the chip with EXTRF; the last close does nothing, as DTR rising does nothing on the
 * UNO.  (TIOCPKT was the other candidate: its packets report flushes and flow control, not an
 * open.)  A second process opening a port that is already open resets nothing, as on the UNO.
 * The bridge while the port is closed: the application's bytes are dropped, none wait for the
 * next open.  While it is open, the host's bytes go to simavr's UART at most as fast as its
 * 64-byte FIFO takes them (UART_IRQ_OUT_XOFF), and are dropped while the receiver is off (the
 * chip's own behaviour: the bytes avrdude sends during a reset are lost on a UNO too).
 * The flash persists across resets (simavr's reset leaves it alone); the application section
 * goes to --flash-file at every reset that finds it changed and at the end.  The boot section
 * is put back at every reset: the UNO's lock bits keep SPM from writing it (simavr 1.6 lets
 * SPM write anywhere).  A halted core (cli; sleep, or a crash) and a blank application wait for
 * the next reset. */
static struct {
    int on;
    uint32_t boot_start;                 /* = the application section's size */
    uint8_t *boot;                       /* the bootloader section's bytes, boot_start .. flashend */
    uint32_t boot_len;
    uint8_t *app;                        /* the application section at the last reset */
    const char *flash_file;
    int port_open, by_port, xoff, halted;
    volatile sig_atomic_t stop;
    unsigned long long resets_port, resets_other, uploads, to_host, from_host;
    unsigned long long dropped_closed, dropped_full, dropped_rx_full, dropped_rx_off;
    double behind_max;                   /* the simulation's worst lag behind real time, s */
} board;

static void on_stop(int sig)
{
    board.stop = sig;
}

/* The flash above the chip's 32 KiB (mirror_flash) follows the flash below it. */
static void mirror_copy(avr_t *avr)
{
    uint32_t size = avr->flashend + 1u;
    if (size < 0x10000u)
        for (uint32_t a = size; a < 0x10000u; a += size) memcpy(avr->flash + a, avr->flash, a + size <= 0x10000u ? size : 0x10000u - a);
}

static void board_save(void)
{
    if (!board.flash_file) return;
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", board.flash_file);
    FILE *f = fopen(tmp, "wb");
    if (!f || fwrite(g.avr->flash, 1, board.boot_start, f) != board.boot_start || fclose(f) || rename(tmp, board.flash_file))
        fail("cannot write --flash-file");
}

/* From on_reset, after simavr has zeroed the I/O registers (the watchdog's reset sets WDRF after it). */
static void board_on_reset(avr_t *avr)
{
    memcpy(avr->flash + board.boot_start, board.boot, board.boot_len);
    if (memcmp(avr->flash, board.app, board.boot_start)) {
        board.uploads++;
        memcpy(board.app, avr->flash, board.boot_start);
        board_save();
    }
    mirror_copy(avr);
    if (board.by_port) {
        avr->data[ADDR_MCUSR] |= 1u << EXTRF_BIT;
        board.resets_port++;
        board.by_port = 0;
    } else {
        board.resets_other++;
    }
    g.rx_q_head = g.rx_q_tail = 0;       /* bytes on their way to the receiver are lost */
    board.halted = 0;
}

static void board_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    board.xoff = value != 0;
}

static void board_tx(uint8_t b)
{
    if (!board.port_open) board.dropped_closed++;
    else if (write(g.pty, &b, 1) == 1) board.to_host++;
    else if (errno == EAGAIN) board.dropped_full++;   /* the host does not read: the bridge's buffer is full */
    else board.dropped_closed++;                      /* closed since the last look */
}

/* Every simulated millisecond (every wall millisecond while the core is halted): the port's open
 * (a reset), the host's bytes into the receiver. */
static void board_service(void)
{
    struct pollfd p = {g.pty, POLLIN, 0};
    poll(&p, 1, 0);
    int open = !(p.revents & POLLHUP);
    if (open && !board.port_open) {
        board.by_port = 1;
        avr_reset(g.avr);
    }
    board.port_open = open;
    if (!open) return;
    int rxen = (g.avr->data[ADDR_UCSR0B] >> RXEN0_BIT) & 1;
    if (p.revents & POLLIN) {
        uint8_t buf[256];
        ssize_t got = read(g.pty, buf, sizeof buf);
        for (ssize_t k = 0; k < got; k++) {
            size_t next = (g.rx_q_head + 1) % sizeof g.rx_q;
            if (!rxen) board.dropped_rx_off++;
            else if (next == g.rx_q_tail) board.dropped_rx_full++;
            else {
                g.rx_q[g.rx_q_head] = buf[k];
                g.rx_q_head = next;
            }
        }
    }
    while (rxen && !board.xoff && g.rx_q_tail != g.rx_q_head) {
        avr_raise_irq(g.irq_uart_in, g.rx_q[g.rx_q_tail]);
        g.rx_q_tail = (g.rx_q_tail + 1) % sizeof g.rx_q;
        board.from_host++;
    }
}

static uint8_t *read_file(const char *path, size_t *len);   /* below, with the replay's */

/* The chip at power-on: the bootloader in its section, the application (if any), PORF. */
static void board_power_on(const char *boot_path, const char *flash_file)
{
    avr_t *avr = g.avr;
    board.on = 1;
    size_t n;
    board.boot = read_file(boot_path, &n);
    if (board.boot_start == 0 || board.boot_start + n > avr->flashend + 1u) fail("--boot does not fit between --boot-start and the end of flash");
    board.boot_len = (uint32_t)n;
    memcpy(avr->flash + board.boot_start, board.boot, n);
    board.flash_file = flash_file;
    if (flash_file && access(flash_file, F_OK) == 0) {
        uint8_t *app = read_file(flash_file, &n);
        if (n != board.boot_start) fail("--flash-file is not the size of the application section");
        memcpy(avr->flash, app, n);
        free(app);
    }
    board.app = malloc(board.boot_start);
    if (!board.app) fail("out of memory");
    memcpy(board.app, avr->flash, board.boot_start);
    avr->codeend = avr->flashend;
    avr->reset_pc = avr->pc = board.boot_start;
    avr->data[ADDR_MCUSR] = 1u << PORF_BIT;
    mirror_copy(avr);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), board_xoff, NULL);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_stop;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    /* `lnoc board` forwards its signals; killed outright, it leaves no board running behind it */
    pid_t parent = getppid();
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) board.stop = SIGTERM;
}

static double wall_now(void);

/* Until a signal (or `end` cycles): paced to real time; a simulation that falls behind (a busy
 * host) does not race to catch up, it goes on from where it is. */
static int board_run(avr_cycle_count_t end)
{
    avr_t *avr = g.avr;
    double real0 = wall_now();
    avr_cycle_count_t cyc0 = avr->cycle, next_pace = 0, next_service = 0;
    while (!board.stop && avr->cycle < end) {
        if (board.halted) {
            /* time goes on (the summary's seconds, --seconds) with no instruction and no plant step:
             * the reset that ends the halt drops every cycle timer and re-arms the plant's */
            double t0 = wall_now();
            usleep(1000);
            avr->cycle += (avr_cycle_count_t)((wall_now() - t0) * F_CPU);
            board_service();
            real0 = wall_now();
            cyc0 = avr->cycle;
            continue;
        }
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) board.halted = 1;
        /* Entering a blank application (erased flash at 0): the chip would run through the erased
         * words to the bootloader, which (no EXTRF) jumps to 0 again, and so on with nothing to see
         * until the next reset.  The board waits for that reset instead of simulating it at full
         * speed (the plant then holds too). */
        if (avr->pc == 0 && avr->flash[0] == 0xFF && avr->flash[1] == 0xFF) board.halted = 2;
        if (avr->cycle >= next_service) {
            next_service = avr->cycle + CYCLES_PER_MS;
            board_service();
        }
        if (avr->cycle >= next_pace) {
            next_pace = avr->cycle + 65536;
            double ahead = (avr->cycle - cyc0) / (double)F_CPU - (wall_now() - real0);
            if (ahead > 0.005) usleep((useconds_t)(ahead * 1e6));
            else if (ahead < -0.1) {
                if (-ahead > board.behind_max) board.behind_max = -ahead;
                real0 = wall_now();
                cyc0 = avr->cycle;
            }
        }
    }
    board_save();
    return board.stop;
}

static void board_summary(double wall)
{
    printf("{\"board\": {\"stopped_by\": \"%s\", \"resets_by_port\": %llu, \"resets_other\": %llu, \"uploads\": %llu, "
           "\"bytes_to_host\": %llu, \"bytes_from_host\": %llu, \"dropped_port_closed\": %llu, "
           "\"dropped_buffer_full\": %llu, \"dropped_receive_queue_full\": %llu, \"dropped_receiver_off\": %llu, \"behind_max_seconds\": %.3f, "
           "\"halted\": \"%s\"}, \"cycles\": %llu, \"sim_seconds\": %.6f, \"wall_seconds\": %.3f, \"plant\": \"%s\"}\n",
           board.stop == SIGINT ? "SIGINT" : board.stop == SIGTERM ? "SIGTERM" : "seconds",
           board.resets_port, board.resets_other, board.uploads, board.to_host, board.from_host,
           board.dropped_closed, board.dropped_full, board.dropped_rx_full, board.dropped_rx_off, board.behind_max,
           board.halted == 2 ? "blank" : board.halted ? "stopped" : "",
           (unsigned long long)g.avr->cycle, g.avr->cycle / (double)F_CPU, wall, pil_kind);
}


/* After simavr's avr_reset has zeroed the I/O registers and dropped the cycle timers
 * (the MCU's own reset hook runs after both): the plant keeps running. */
static void on_reset(avr_t *avr)
{
    if (g.mcu_reset) g.mcu_reset(avr);
    if (board.on) board_on_reset(avr);
    if (g.n_resets < MAX_EVENTS) g.resets[g.n_resets] = avr->cycle;
    g.n_resets++;
    g.timer_on = 0;
    if (g.replay) return;
    rx_noise_arm(avr);
    avr_cycle_count_t now = avr->cycle;
    avr_cycle_timer_register(avr, g.next_motor > now ? g.next_motor - now : 1, plant_tick, NULL);
    if (g.enc >= 0) {
        uint8_t pins = avr->data[ADDR_PIND] & (uint8_t)~((1u << ENC_A_PIN) | (1u << ENC_B_PIN));
        if (g.pin_a > 0) pins |= 1u << ENC_A_PIN;
        if (g.pin_b > 0) pins |= 1u << ENC_B_PIN;
        avr->data[ADDR_PIND] = pins;
    }
    for (int i = 0; i < pil_ns; i++) {
        const pil_input_t *in = &pil_inputs[i];
        if (in->kind == PIL_DIGITAL && g.level[i] >= 0) {
            uint8_t v = avr->data[in->pin_addr] & (uint8_t)~(1u << in->bit);
            avr->data[in->pin_addr] = (uint8_t)(v | (g.level[i] ? 1u << in->bit : 0u));
        }
    }
}

static void print_cycles(const char *name, const avr_cycle_count_t *c, unsigned n)
{
    printf(", \"%s\": [", name);
    for (unsigned k = 0; k < n && k < MAX_EVENTS; k++) printf("%s%llu", k ? ", " : "", (unsigned long long)c[k]);
    printf("]");
}

/* Blocking while the reader is merely slow (no byte lost); gives up when it has gone. */
static void pty_write(uint8_t b)
{
    while (write(g.pty, &b, 1) != 1) {
        struct pollfd p = {g.pty, POLLOUT, 0};
        if (errno != EAGAIN && errno != EINTR) { g.pty = -1; return; }
        if (poll(&p, 1, 1000) > 0 && (p.revents & POLLHUP)) { g.pty = -1; return; }
    }
}

/* A raw pty (its slave's name in pty_name), LINK a symlink to its slave (none when "-"); returns
 * when a reader has opened the slave, or at once when !wait_reader. */
static char pty_name[256];

static int pty_open(const char *link, int wait_reader)
{
    int m = posix_openpt(O_RDWR | O_NOCTTY);
    if (m < 0 || grantpt(m) || unlockpt(m)) fail("cannot create a pseudo-terminal");
    const char *slave = ptsname(m);
    int s = open(slave, O_RDWR | O_NOCTTY);      /* set raw mode, then close: the master */
    if (s < 0) fail("cannot open the pty slave"); /* shows POLLHUP until a reader opens it */
    struct termios t;
    tcgetattr(s, &t);
    cfmakeraw(&t);
    tcsetattr(s, TCSANOW, &t);
    close(s);
    snprintf(pty_name, sizeof pty_name, "%s", slave);
    if (strcmp(link, "-")) {
        unlink(link);
        if (symlink(slave, link)) fail("cannot create the --pty link");
    }
    while (wait_reader) {
        struct pollfd p = {m, 0, 0};
        poll(&p, 1, 20);
        if (!(p.revents & POLLHUP)) break;
    }
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    return m;
}

static double wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void uart_byte(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    g.uart_bytes++;
    if (g.uart_out) fputc(b, g.uart_out);
    if (board.on) board_tx(b);
    else if (g.pty >= 0) pty_write(b);
    if (!g.replay) return;
    if (g.hello_got < HELLO_BYTES) {
        if (++g.hello_got == HELLO_BYTES) g.replay_ready = 1;
        return;
    }
    if (++g.resp_got == g.resp_len) {
        g.resp_got = 0;
        g.responses++;
        g.replay_ready = 1;
    }
}

static void rx_queue(const uint8_t *b, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        size_t next = (g.rx_q_head + 1) % sizeof g.rx_q;
        if (next == g.rx_q_tail) fail("UART0 receive queue overflow in the harness (send less at once)");
        g.rx_q[g.rx_q_head] = b[k];
        g.rx_q_head = next;
    }
}

/* Once per simulated millisecond: due --rx lines and pty input into the queue, then at most
 * 32 queued bytes into simavr's UART (whose FIFO holds 64 and delivers them at the baud rate). */
static void rx_service(void)
{
    double t = g.avr->cycle / (double)F_CPU;
    while (g.rx_next < g.rx_count && g.rx_t[g.rx_next] <= t) {
        rx_queue(g.rx_bytes[g.rx_next], g.rx_n[g.rx_next]);
        g.rx_next++;
    }
    if (g.pty >= 0) {
        uint8_t buf[256];
        ssize_t got = read(g.pty, buf, sizeof buf);
        if (got > 0) rx_queue(buf, (size_t)got);
    }
    for (int k = 0; k < 32 && g.rx_q_tail != g.rx_q_head; k++) {
        avr_raise_irq(g.irq_uart_in, g.rx_q[g.rx_q_tail]);
        g.rx_q_tail = (g.rx_q_tail + 1) % sizeof g.rx_q;
        g.rx_injected++;
    }
}

/* --rx-noise: one byte a line-byte time, straight into simavr's UART (its FIFO never holds more
 * than a byte or two: the firmware reads each within microseconds). */
static uint8_t rx_noise_byte(void)
{
    if (g.rxn_pos == g.rxn_len) {
        g.rxn_pos = 0;
        return 0;
    }
    g.rxn_pos++;
    g.rxn_state = g.rxn_state * 1664525u + 1013904223u;
    return (uint8_t)(g.rxn_state >> 24);
}

static avr_cycle_count_t rx_noise_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (when / (double)F_CPU >= g.rxn_t1) return 0;
    uint8_t b = rx_noise_byte();
    if (!(avr->data[ADDR_UCSR0B] & (1u << RXEN0_BIT))) {
        g.rxn_unheard++;   /* the receiver is off: simavr drops it */
    } else {
        avr_raise_irq(g.irq_uart_in, b);
        g.rxn_bytes++;
        if (b) g.rxn_seg++;
        else if (g.rxn_seg) {
            g.rxn_frames++;
            g.rxn_seg = 0;
        }
    }
    return when + g.rxn_cycles;
}

static void rx_fifo_full(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (value) g.rxn_fifo_full++;
}

static void rx_noise_arm(avr_t *avr)
{
    avr_cycle_count_t at = (avr_cycle_count_t)(g.rxn_t0 * F_CPU), now = avr->cycle;
    if (g.rxn_cycles && g.rxn_t1 > now / (double)F_CPU) avr_cycle_timer_register(avr, at > now ? at - now : g.rxn_cycles, rx_noise_tick, NULL);
}

static void read_rx_schedule(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) fail("cannot open --rx file");
    char line[8192];
    size_t cap = 0;
    while (fgets(line, sizeof line, f)) {
        double t;
        char hex[8000];
        if (sscanf(line, "%lf %7999s", &t, hex) != 2) continue;
        size_t n = strlen(hex) / 2;
        if (g.rx_count == cap) {
            cap = cap ? 2 * cap : 64;
            g.rx_t = realloc(g.rx_t, cap * sizeof *g.rx_t);
            g.rx_bytes = realloc(g.rx_bytes, cap * sizeof *g.rx_bytes);
            g.rx_n = realloc(g.rx_n, cap * sizeof *g.rx_n);
            if (!g.rx_t || !g.rx_bytes || !g.rx_n) fail("out of memory");
        }
        uint8_t *b = malloc(n ? n : 1);
        if (!b) fail("out of memory");
        for (size_t k = 0; k < n; k++) {
            unsigned v;
            if (sscanf(hex + 2 * k, "%2x", &v) != 1) fail("--rx: a line is not T HEX");
            b[k] = (uint8_t)v;
        }
        g.rx_t[g.rx_count] = t;
        g.rx_bytes[g.rx_count] = b;
        g.rx_n[g.rx_count] = n;
        g.rx_count++;
    }
    fclose(f);
}

static void send_request(void)
{
    for (size_t i = 0; i < g.req_len; i++) avr_raise_irq(g.irq_uart_in, g.req[g.req_pos + i]);
    g.req_pos += g.req_len;
    g.requests_sent++;
    g.replay_ready = 0;
}

static uint8_t *read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f) fail(strerror(errno));
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *buf = malloc((size_t)n + 1);
    if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) fail("cannot read the replay requests");
    fclose(f);
    *len = (size_t)n;
    return buf;
}

/* Per 1 ms line, one value per actuator, PWM-quantised as the firmware writes it
 * (value = min(floor(255 |u| / full), 255), sign for an H-bridge) and held for 1 ms. */
static int openloop(void)
{
    double x[MAX_X], applied[MAX_IO], truth[MAX_IO];
    for (int i = 0; i < pil_nx; i++) x[i] = pil_x0[i];
    long k = 0;
    int enc = -1;
    for (int i = 0; i < pil_ns; i++) if (pil_inputs[i].kind == PIL_ENCODER && enc < 0) enc = i;
    for (;;) {
        pil_plant_truth(x, truth);
        printf("%.6f", k * 1e-3);
        for (int i = 0; i < pil_nx; i++) printf(" %.17g", x[i]);
        if (enc >= 0) {
            const pil_input_t *e = &pil_inputs[enc];
            printf(" %ld", (long)floor((truth[enc] - e->offset) * e->a / e->b));
        }
        printf("\n");
        int got = 0;
        for (int j = 0; j < pil_nu; j++) {
            double u;
            if (scanf("%lf", &u) != 1) break;
            got++;
            const pil_output_t *o = &pil_outputs[j];
            int value = (int)floor(255.0 * fabs(u) / o->full);
            if (value > 255) value = 255;
            if (o->kind == PIL_HBRIDGE) {
                int sign = u > 0 ? 1 : (u < 0 ? -1 : 0);
                applied[j] = sign * o->full * value / 255.0;
            } else {
                applied[j] = u > 0 ? o->full * value / 255.0 : 0.0;
            }
        }
        if (got < pil_nu) break;
        for (int i = 0; i < (int)(CYCLES_PER_MS / MOTOR_STEP_CYCLES); i++) pil_plant_advance(x, applied, MOTOR_DT);
        k++;
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *uart_path = NULL, *plant_path = NULL, *replay_path = NULL, *pty_link = NULL;
    const char *boot_path = NULL, *flash_file = NULL, *mcu = "atmega328p";
    double seconds = -1.0;   /* not given: 1 s, a board until stopped */
    unsigned dump_addr[MAX_DUMPS], dump_len[MAX_DUMPS];
    int n_dumps = 0;
    g.stuck_t = g.noise_t = g.nan_t = INFINITY;
    g.pty = -1;
    g.nan_done = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--openloop")) return openloop();
        if (!v) fail("option without a value");
        if (!strcmp(a, "--elf")) elf = v;
        else if (!strcmp(a, "--seconds")) seconds = atof(v);
        else if (!strcmp(a, "--uart")) uart_path = v;
        else if (!strcmp(a, "--plant")) plant_path = v;
        else if (!strcmp(a, "--period-cycles")) g.period_cycles = (unsigned long)atol(v);
        else if (!strcmp(a, "--stuck")) g.stuck_t = atof(v);
        else if (!strcmp(a, "--noise")) {
            if (sscanf(v, "%lf,%lf,%u", &g.noise_t, &g.noise_dur, &g.noise_seed) != 3) fail("--noise T,DUR,SEED");
        } else if (!strcmp(a, "--nan")) {
            if (sscanf(v, "%lf,%u", &g.nan_t, &g.nan_addr) != 2) fail("--nan T,ADDR");
            g.nan_done = 0;
        } else if (!strcmp(a, "--dump")) {
            if (n_dumps == MAX_DUMPS || sscanf(v, "%u,%u", &dump_addr[n_dumps], &dump_len[n_dumps]) != 2)
                fail("--dump ADDR,LEN (at most 8)");
            n_dumps++;
        } else if (!strcmp(a, "--replay")) replay_path = v;
        else if (!strcmp(a, "--pty")) pty_link = v;
        else if (!strcmp(a, "--isr-stats")) { g.isr_stats = atoi(v); }
        else if (!strcmp(a, "--boot")) boot_path = v;
        else if (!strcmp(a, "--boot-start")) board.boot_start = (uint32_t)strtoul(v, NULL, 0);
        else if (!strcmp(a, "--flash-file")) flash_file = v;
        else if (!strcmp(a, "--mcu")) mcu = v;
        else if (!strcmp(a, "--rx")) read_rx_schedule(v);
        else if (!strcmp(a, "--rx-noise")) {
            unsigned long long cyc;
            if (sscanf(v, "%lf,%lf,%u,%u,%llu", &g.rxn_t0, &g.rxn_t1, &g.rxn_len, &g.rxn_state, &cyc) != 5 || !cyc)
                fail("--rx-noise T0,T1,LEN,SEED,CYCLES");
            g.rxn_cycles = (avr_cycle_count_t)cyc;
        }
        else if (!strcmp(a, "--req-len")) g.req_len = (size_t)atol(v);
        else if (!strcmp(a, "--resp-len")) g.resp_len = (size_t)atol(v);
        else { fprintf(stderr, "pil: unknown option %s\n", a); return 2; }
        i++;
    }
    if (boot_path ? elf || replay_path || !pty_link : !elf)
        fail(boot_path ? "--boot takes --pty and no --elf or --replay (the application comes through the bootloader)"
                       : "--elf is required");

    g.avr = avr_make_mcu_by_name(mcu);
    if (!g.avr) fail("simavr does not know the --mcu");
    avr_init(g.avr);
    g.avr->frequency = F_CPU;
    if (elf) {
        elf_firmware_t fw;
        memset(&fw, 0, sizeof fw);
        if (elf_read_firmware(elf, &fw) != 0) fail("cannot read the ELF");
        snprintf(fw.mmcu, sizeof fw.mmcu, "%s", mcu);
        fw.frequency = F_CPU;
        avr_load_firmware(g.avr, &fw);
    }
    mirror_flash(g.avr);
    g.avr->sleep = no_sleep;
    g.avr->log = 0;
    g.mcu_reset = g.avr->reset;   /* avr_init has run it already: only later resets reach on_reset */
    g.avr->reset = on_reset;
    if (boot_path) board_power_on(boot_path, flash_file);

    uint32_t flags = 0;
    avr_ioctl(g.avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
    avr_ioctl(g.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_byte, NULL);
    g.irq_uart_in = avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), rx_fifo_full, NULL);
    if (g.isr_stats)
        avr_irq_register_notify(avr_get_interrupt_irq(g.avr, AVR_INT_ANY) + AVR_INT_IRQ_RUNNING, isr_running, NULL);
    g.irq_a = avr_io_getirq(g.avr, AVR_IOCTL_IOPORT_GETIRQ('D'), ENC_A_PIN);
    g.irq_b = avr_io_getirq(g.avr, AVR_IOCTL_IOPORT_GETIRQ('D'), ENC_B_PIN);
    g.avr->vcc = g.avr->avcc = g.avr->aref = 5000;   /* mV: the UNO's 5 V, AVcc the ADC's reference */
    if (pil_nx > MAX_X || pil_nu > MAX_IO || pil_ns > MAX_IO || pil_ny > MAX_IO) fail("plant too large for the harness");
    g.enc = -1;
    for (int i = 0; i < pil_ns; i++) {
        const pil_input_t *in = &pil_inputs[i];
        g.level[i] = -1;
        g.mv[i] = 0xFFFFFFFFu;
        if (in->kind == PIL_ENCODER && g.enc < 0) g.enc = i;
        else if (in->kind == PIL_ANALOG) g.irq_in[i] = avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + in->channel);
        else if (in->kind == PIL_DIGITAL) g.irq_in[i] = avr_io_getirq(g.avr, AVR_IOCTL_IOPORT_GETIRQ(in->port), in->bit);
    }
    for (int i = 0; i < pil_nx; i++) g.x[i] = pil_x0[i];
    pil_plant_truth(g.x, g.truth);
    read_actuators();
    drive_sensors();

    if (uart_path && !(g.uart_out = fopen(uart_path, "wb"))) fail("cannot open --uart file");
    if (plant_path && !(g.plant_out = fopen(plant_path, "wb"))) fail("cannot open --plant file");

    if (!g.period_cycles) g.period_cycles = CYCLES_PER_MS;
    g.pin_a = g.pin_b = -1;
    g.driven_count = g.enc >= 0 ? encoder_target() : 0;
    drive_count(g.driven_count);

    if (replay_path) {
        g.replay = 1;
        g.req = read_file(replay_path, &g.req_len_total);
        if (!g.req_len || !g.resp_len || g.req_len_total % g.req_len) fail("--replay needs --req-len and --resp-len");
        if (g.req_len > 60) fail("a request longer than simavr's 64-byte UART FIFO");
    } else {
        g.next_motor = g.avr->cycle + MOTOR_STEP_CYCLES;
        avr_cycle_timer_register(g.avr, MOTOR_STEP_CYCLES, plant_tick, NULL);
        rx_noise_arm(g.avr);
    }

    if (board.on) {
        g.pty = pty_open(pty_link, 0);
        printf("{\"ready\": true, \"pty\": \"%s\", \"link\": \"%s\", \"plant\": \"%s\"}\n", pty_name, pty_link, pil_kind);
        fflush(stdout);
        double wall0 = wall_now();
        board_run(seconds < 0 ? ~(avr_cycle_count_t)0 : (avr_cycle_count_t)(seconds * F_CPU));
        close(g.pty);
        if (strcmp(pty_link, "-")) unlink(pty_link);
        if (g.uart_out) fclose(g.uart_out);
        board_summary(wall_now() - wall0);
        return 0;
    }
    if (seconds < 0) seconds = 1.0;
    if (pty_link) g.pty = pty_open(pty_link, 1);

    avr_cycle_count_t end = (avr_cycle_count_t)(seconds * F_CPU);
    clock_t wall0 = clock();
    double real0 = wall_now();
    avr_cycle_count_t next_pace = 0, next_rx = 0;
    int state = cpu_Running;
    while (g.avr->cycle < end) {
        state = avr_run(g.avr);
        if (!g.replay && (g.rx_count || pty_link) && g.avr->cycle >= next_rx) {
            next_rx = g.avr->cycle + CYCLES_PER_MS;
            rx_service();
        }
        if (pty_link && g.avr->cycle >= next_pace) {   /* every 4 ms: pace to real time */
            next_pace = g.avr->cycle + 65536;
            double ahead = g.avr->cycle / (double)F_CPU - (wall_now() - real0);
            if (ahead > 0.005) usleep((useconds_t)(ahead * 1e6));
        }
        if (state == cpu_Done || state == cpu_Crashed) break;
        if (g.replay && g.replay_ready) {
            if (g.req_pos >= g.req_len_total) break;
            send_request();
        }
    }
    double wall = (double)(clock() - wall0) / CLOCKS_PER_SEC;
    if (pty_link) {
        usleep(300000);          /* let the reader drain the pty before it goes away */
        if (g.pty >= 0) close(g.pty);
        unlink(pty_link);
    }
    if (g.uart_out) fclose(g.uart_out);
    if (g.plant_out) fclose(g.plant_out);

    printf("{\"cycles\": %llu, \"sim_seconds\": %.6f, \"wall_seconds\": %.3f, \"uart_bytes\": %llu, "
           "\"tick0_cycle\": %llu, \"state\": %d, \"plant\": \"%s\", \"nx\": %d, \"ny\": %d, \"nu\": %d, "
           "\"responses\": %zu, \"rx_bytes\": %llu, \"x\": [",
           (unsigned long long)g.avr->cycle, g.avr->cycle / (double)F_CPU, wall,
           (unsigned long long)g.uart_bytes, (unsigned long long)g.tick0, state, pil_kind, pil_nx, pil_ny, pil_nu,
           g.responses, (unsigned long long)g.rx_injected);
    for (int i = 0; i < pil_nx; i++) printf("%s%.17g", i ? ", " : "", g.x[i]);
    printf("], \"rx_noise\": {\"bytes\": %llu, \"frames\": %llu, \"unheard\": %llu, \"fifo_full\": %llu}",
           (unsigned long long)g.rxn_bytes, (unsigned long long)g.rxn_frames, (unsigned long long)g.rxn_unheard,
           (unsigned long long)g.rxn_fifo_full);
    printf(", \"dumps\": [");
    for (int k = 0; k < n_dumps; k++) {
        printf("%s\"", k ? ", " : "");
        for (unsigned j = 0; j < dump_len[k]; j++) printf("%02x", g.avr->data[dump_addr[k] + j]);
        printf("\"");
    }
    printf("]");
    if (g.isr_stats) {
        printf(", \"isr\": {");
        for (int v = 0, first = 1; v < 64; v++) {
            if (!g.isr_n[v]) continue;
            printf("%s\"%d\": [%llu, %u, %u, %llu]", first ? "" : ", ", v, (unsigned long long)g.isr_n[v],
                   g.isr_min[v], g.isr_max[v], (unsigned long long)g.isr_sum[v]);
            first = 0;
        }
        printf("}");
    }
    print_cycles("resets", g.resets, g.n_resets);
    print_cycles("timer_starts", g.starts, g.n_starts);
    printf("}\n");
    if (state == cpu_Crashed) return 3;
    return 0;
}
