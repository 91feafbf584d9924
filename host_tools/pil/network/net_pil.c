/* lnoc networked PIL harness: n board firmwares, each on its own simulated ATmega328P
 * (n avr_t in this one process), their plants and sensors, and the hub that is their network
 * (docs/network-pil.md): the ten agents of a consensus model, or one manipulator board with
 * no neighbours and the true arm as its plant.
 *
 * The boards run in lockstep: every QUANTUM cycles (10 us) each core is run up to the
 * common time, then the hub acts.  A cycle timer on every board every QUANTUM keeps a
 * sleeping core from jumping past the others.
 *
 * Each board's UART is its network port; the hub owns both ends of every line:
 * - sensor frames: for board b's tick k (at its Timer2 start + (k + 1) periods) the hub
 *   samples plant b's sensors `--lead` cycles before the tick (net_sense at the plant time,
 *   tick k at t = k h) and sends them as a sensor frame (source 0), on the board before its tick;
 * - board frames: what board b transmits (what it measured, the tick, the outputs it applies)
 *   is, once its last byte is out, checked (CRC) and its outputs applied to plant b (zero-order
 *   hold until b's next frame), and forwarded to each neighbour of b: per neighbour frame one
 *   uniform draw d, a hash of (seed, sender, receiver, tick): lost if d < --loss, else corrupted
 *   (one bit of one data byte, placed by a seeded xorshift64* stream) if d < --loss + --corrupt.
 *   The same seed strikes the same frames at --loss P as at --corrupt P;
 * - each board's receive line carries one frame at a time, at the baud rate (11 bits a byte,
 *   as simavr counts them); frames queue in the hub, sensor frames first.
 *
 *   net_pil --board A1.elf ... --board An.elf --seconds S --baud B --lead CYCLES
 *           [--loss P] [--corrupt P] [--seed N] [--log X.bin] [--dump BOARD,ADDR,LEN]...
 *
 * The log has one row per tick k: for each board its sensed values (NET_N_IN doubles), the
 * outputs of its frame of tick k, and the seconds from tick k to the sampling and to the
 * outputs' application (NaN when none arrived).  The summary is one JSON object on stdout:
 * per board the hub's counts and the dumps (hex of RAM, data-space addresses). */
#define _GNU_SOURCE
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>

#include "net.h"
#include "net_model.h"

#define F_CPU 16000000UL
#define QUANTUM 160
#define PLANT_DT_CYCLES 1600        /* RK4 step of the plants: 100 us, cut at every event */
#define ADDR_TCCR2B 0xB1
#define WIRE_MAX 128                /* a transmitted frame's bytes, up to its delimiter */
#if NET_WIRE_MAX > WIRE_MAX
#error "frames longer than the harness's buffers"
#endif
#define QUEUE_MAX 32
#define MAX_DUMPS 128

typedef struct {
    uint8_t b[WIRE_MAX];
    int n;
} wire_t;

typedef struct {
    avr_t *avr;
    avr_irq_t *uart_in;
    avr_cycle_count_t start;        /* cycle Timer2 got its clock (0: not yet) */
    long next_sensor;               /* tick of the next sensor frame */
    double x[NET_MAX_STATE], u[NET_MAX_OUT];   /* plant state and the outputs held */
    avr_cycle_count_t plant_cycle;  /* the plant is integrated up to here */
    uint8_t tx[WIRE_MAX];           /* bytes of the frame being transmitted */
    int tx_n;
    wire_t done[4];                 /* transmitted frames waiting for their last bit */
    avr_cycle_count_t done_at[4];
    int n_done;
    wire_t queue[QUEUE_MAX];        /* frames for this board's receive line */
    int q_head, q_len;
    avr_cycle_count_t line_free;    /* its receive line is free from this cycle */
    /* counts */
    long sensor_sent, sensor_late, tx_good, tx_bad, tx_overlong, tx_backlog, queue_full, rx_bytes;
    long fwd[NET_MAX_DEG], dropped[NET_MAX_DEG], corrupted[NET_MAX_DEG];   /* by receiving neighbour */
    int crashed;
} board_t;

static struct {
    board_t b[NET_MAX_AGENTS];
    int n;
    double loss, corrupt;
    uint64_t draw_key, rng_where;   /* the seed of the frames' draws; where a corruption strikes */
    avr_cycle_count_t byte_cycles, lead, period;
    long n_ticks;
    double *log;                    /* n_ticks x n x LOG_COLS */
} g;

static void fail(const char *what)
{
    fprintf(stderr, "net_pil: %s\n", what);
    exit(3);
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

/* xorshift64*: uniform in [0, 1) */
static double uniform(uint64_t *state)
{
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    return (double)((*state * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

/* The draw of one neighbour frame, a function of (seed, sender, receiver, tick) alone (splitmix64):
 * the same frames fail whatever the order in which the hub routes the frames of one quantum. */
static double frame_draw(int sender, int receiver, long tick)
{
    uint64_t z = g.draw_key + ((uint64_t)tick << 16) + ((uint64_t)sender << 8) + (uint64_t)receiver;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (double)(z >> 11) / 9007199254740992.0;
}

/* -- frames: firmware/agent/net.c, compiled here too ------------------------------------ */

static void encode_sensor(uint16_t tick, const double *y, wire_t *w)
{
    net_frame_t f = {.source = NET_SOURCE_SENSOR, .tick = tick};
    for (unsigned j = 0; j < NET_N_IN; j++) f.in[j] = (float)y[j];
    w->n = net_encode(&f, w->b);
}

/* An agent frame's (source, tick, u) when its COBS, length, version and CRC are right; 0 otherwise. */
static int decode_agent(const wire_t *w, net_frame_t *f)
{
    net_rx_t rx;
    memset(&rx, 0, sizeof rx);
    uint8_t r = NET_RX_NONE;
    for (int k = 0; k < w->n; k++) r = net_rx_byte(&rx, w->b[k], f);
    return r == NET_RX_FRAME && f->source != NET_SOURCE_SENSOR;
}

/* One bit of one data byte (not a COBS code byte, not the delimiter), never to zero:
 * the frame stays one frame and fails its CRC. */
static void corrupt(wire_t *w)
{
    uint8_t is_code[WIRE_MAX] = {0};
    for (int i = 0; i < w->n - 1; i += w->b[i] ? w->b[i] : 1) is_code[i] = 1;
    int data[WIRE_MAX], nd = 0;
    for (int i = 0; i < w->n - 1; i++) if (!is_code[i]) data[nd++] = i;
    if (!nd) return;
    int at = data[(int)(uniform(&g.rng_where) * nd) % nd];
    int bit = (int)(uniform(&g.rng_where) * 8) % 8;
    if ((w->b[at] ^ (1u << bit)) == 0) bit = (bit + 1) % 8;
    w->b[at] ^= (uint8_t)(1u << bit);
}

/* -- plants ----------------------------------------------------------------------------- */

static void rk4(int i, double *x, const double *u, double dt)
{
    double k1[NET_MAX_STATE], k2[NET_MAX_STATE], k3[NET_MAX_STATE], k4[NET_MAX_STATE], y[NET_MAX_STATE];
    int s = net_n_state;
    net_rhs(i, x, u, k1);
    for (int j = 0; j < s; j++) y[j] = x[j] + 0.5 * dt * k1[j];
    net_rhs(i, y, u, k2);
    for (int j = 0; j < s; j++) y[j] = x[j] + 0.5 * dt * k2[j];
    net_rhs(i, y, u, k3);
    for (int j = 0; j < s; j++) y[j] = x[j] + dt * k3[j];
    net_rhs(i, y, u, k4);
    for (int j = 0; j < s; j++) x[j] += dt / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
}

static void plant_to(int i, avr_cycle_count_t cycle)
{
    board_t *b = &g.b[i];
    while (b->plant_cycle < cycle) {
        avr_cycle_count_t d = cycle - b->plant_cycle;
        if (d > PLANT_DT_CYCLES) d = PLANT_DT_CYCLES;
        rk4(i, b->x, b->u, d / (double)F_CPU);
        b->plant_cycle += d;
    }
}

#define LOG_COLS (NET_N_IN + NET_N_OUT + 2)

static double *log_row(long tick, int i)
{
    return g.log + ((size_t)tick * g.n + (size_t)i) * (size_t)LOG_COLS;
}

/* Plant time at a cycle of board b's clock: tick k at t = k h. */
static double plant_time(const board_t *b, avr_cycle_count_t cycle)
{
    return ((double)cycle - (double)b->start) / F_CPU - net_h;
}

/* -- the hub ---------------------------------------------------------------------------- */

static void enqueue(int i, const wire_t *w, int first)
{
    board_t *b = &g.b[i];
    if (b->q_len == QUEUE_MAX) { b->queue_full++; return; }
    if (first) {
        b->q_head = (b->q_head + QUEUE_MAX - 1) % QUEUE_MAX;
        b->queue[b->q_head] = *w;
    } else {
        b->queue[(b->q_head + b->q_len) % QUEUE_MAX] = *w;
    }
    b->q_len++;
}

static void uart_byte(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    board_t *b = param;
    if (b->tx_n < WIRE_MAX) b->tx[b->tx_n++] = (uint8_t)value;
    else b->tx_overlong++;
    if (value != 0) return;
    if (b->tx_n > 1 && b->n_done == 4) b->tx_backlog++;   /* five frames out within one quantum: not a board's pace */
    else if (b->tx_n > 1) {
        wire_t *w = &b->done[b->n_done];
        memcpy(w->b, b->tx, (size_t)b->tx_n);
        w->n = b->tx_n;
        b->done_at[b->n_done++] = b->avr->cycle + g.byte_cycles;   /* its stop bit */
    }
    b->tx_n = 0;
}

/* A frame board i finished sending: its u to its plant, the frame to its neighbours. */
static void route(int i, const wire_t *w, avr_cycle_count_t at)
{
    board_t *b = &g.b[i];
    net_frame_t f;
    long k = (long)((at - b->start) / g.period) - 1;   /* the tick of this period */
    if (decode_agent(w, &f) && f.source == i + 1) {
        k += (int16_t)(uint16_t)(f.tick - (uint16_t)k);  /* the frame's 16-bit tick, unwrapped */
        plant_to(i, at);
        for (int j = 0; j < net_n_out; j++) b->u[j] = f.out[j];
        b->tx_good++;
        if (k >= 0 && k < g.n_ticks) {
            double *row = log_row(k, i);
            for (int j = 0; j < net_n_out; j++) row[NET_N_IN + j] = f.out[j];
            row[NET_N_IN + NET_N_OUT + 1] = plant_time(b, at) - (double)k * net_h;
        }
    } else {
        b->tx_bad++;
    }
    for (int s = 0; s < net_deg[i]; s++) {
        int j = net_nb[i][s] - 1;
        double d = frame_draw(i, j, k);   /* one draw: the same frames fail at loss P as at corrupt P */
        if (d < g.loss) { b->dropped[s]++; continue; }
        wire_t c = *w;
        if (d < g.loss + g.corrupt) { corrupt(&c); b->corrupted[s]++; }
        b->fwd[s]++;
        enqueue(j, &c, 0);
    }
}

static void send_sensor(int i, avr_cycle_count_t now)
{
    board_t *b = &g.b[i];
    long k = b->next_sensor++;
    plant_to(i, now);
    double y[NET_MAX_IN];
    net_sense(i, plant_time(b, now), b->x, y);
    wire_t w;
    encode_sensor((uint16_t)k, y, &w);
    if (k < g.n_ticks) {
        memcpy(log_row(k, i), y, sizeof(double) * (size_t)NET_N_IN);
        log_row(k, i)[NET_N_IN + NET_N_OUT] = plant_time(b, now) - (double)k * net_h;
    }
    enqueue(i, &w, 1);
    b->sensor_sent++;
    avr_cycle_count_t tick_at = b->start + (avr_cycle_count_t)(k + 1) * g.period;
    avr_cycle_count_t from = b->line_free > now ? b->line_free : now;
    if (from + (avr_cycle_count_t)w.n * g.byte_cycles > tick_at) b->sensor_late++;
}

static void hub(avr_cycle_count_t now)
{
    for (int i = 0; i < g.n; i++) {
        board_t *b = &g.b[i];
        if (!b->start && (b->avr->data[ADDR_TCCR2B] & 7)) {
            b->start = now;
            b->plant_cycle = now;   /* the plants start with the boards' clocks */
        }
        if (!b->start) continue;
        while (b->n_done && b->done_at[0] <= now) {
            wire_t w = b->done[0];
            avr_cycle_count_t at = b->done_at[0];
            memmove(b->done, b->done + 1, sizeof b->done[0] * (size_t)(b->n_done - 1));
            memmove(b->done_at, b->done_at + 1, sizeof b->done_at[0] * (size_t)(b->n_done - 1));
            b->n_done--;
            route(i, &w, at);
        }
        avr_cycle_count_t due = b->start + (avr_cycle_count_t)(b->next_sensor + 1) * g.period - g.lead;
        if (now >= due) send_sensor(i, now);
    }
    for (int i = 0; i < g.n; i++) {
        board_t *b = &g.b[i];
        if (!b->q_len || b->line_free > now) continue;
        wire_t *w = &b->queue[b->q_head];
        for (int k = 0; k < w->n; k++) avr_raise_irq(b->uart_in, w->b[k]);
        b->rx_bytes += w->n;
        b->line_free = now + (avr_cycle_count_t)w->n * g.byte_cycles;
        b->q_head = (b->q_head + 1) % QUEUE_MAX;
        b->q_len--;
    }
}

static avr_cycle_count_t heartbeat(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)param;
    return when + QUANTUM;
}

static void load_board(board_t *b, const char *elf)
{
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) fail("cannot read an ELF");
    strcpy(fw.mmcu, "atmega328p");
    fw.frequency = F_CPU;
    b->avr = avr_make_mcu_by_name(fw.mmcu);
    if (!b->avr) fail("simavr does not know atmega328p");
    avr_init(b->avr);
    b->avr->frequency = F_CPU;
    avr_load_firmware(b->avr, &fw);
    b->avr->sleep = no_sleep;
    b->avr->log = 0;
    uint32_t flags = 0;
    avr_ioctl(b->avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
    avr_ioctl(b->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_byte, b);
    b->uart_in = avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_cycle_timer_register(b->avr, QUANTUM, heartbeat, NULL);
}

/* A double as JSON (Python's json reads NaN and Infinity): a diverged plant still gives a summary. */
static void print_double(double v)
{
    if (isnan(v)) printf("NaN");
    else if (isinf(v)) printf(v > 0 ? "Infinity" : "-Infinity");
    else printf("%.17g", v);
}

static void print_counts(const char *name, const long *v, int n)
{
    printf(", \"%s\": [", name);
    for (int s = 0; s < n; s++) printf("%s%ld", s ? ", " : "", v[s]);
    printf("]");
}

int main(int argc, char **argv)
{
    const char *elves[NET_MAX_AGENTS], *log_path = NULL;
    int n_elves = 0, n_dumps = 0;
    unsigned dump_board[MAX_DUMPS], dump_addr[MAX_DUMPS], dump_len[MAX_DUMPS];
    double seconds = 1.0, baud = 250000;
    unsigned long long seed = 0;
    g.lead = 0;
    for (int i = 1; i + 1 < argc; i += 2) {
        const char *a = argv[i], *v = argv[i + 1];
        if (!strcmp(a, "--board")) {
            if (n_elves == NET_MAX_AGENTS) fail("too many --board");
            elves[n_elves++] = v;
        } else if (!strcmp(a, "--seconds")) seconds = atof(v);
        else if (!strcmp(a, "--baud")) baud = atof(v);
        else if (!strcmp(a, "--lead")) g.lead = (avr_cycle_count_t)atoll(v);
        else if (!strcmp(a, "--loss")) g.loss = atof(v);
        else if (!strcmp(a, "--corrupt")) g.corrupt = atof(v);
        else if (!strcmp(a, "--seed")) seed = strtoull(v, NULL, 10);
        else if (!strcmp(a, "--log")) log_path = v;
        else if (!strcmp(a, "--dump")) {
            if (n_dumps == MAX_DUMPS || sscanf(v, "%u,%u,%u", &dump_board[n_dumps], &dump_addr[n_dumps],
                                                &dump_len[n_dumps]) != 3) fail("--dump BOARD,ADDR,LEN");
            n_dumps++;
        } else { fprintf(stderr, "net_pil: unknown option %s\n", a); return 2; }
    }
    if (n_elves != net_n) fail("give one --board ELF per agent of the model, in order");
    if (net_n_in != (int)NET_N_IN || net_n_out != (int)NET_N_OUT)
        fail("net_model.c and net_config.h disagree on the frames: rebuild the harness");
    g.n = n_elves;
    g.period = (avr_cycle_count_t)(net_h * F_CPU + 0.5);
    /* simavr delivers a byte in 11 bit times, in whole microseconds */
    g.byte_cycles = (avr_cycle_count_t)ceil(11e6 / baud) * (F_CPU / 1000000);
    g.n_ticks = (long)(seconds / net_h) + 2;
    size_t log_len = (size_t)g.n_ticks * (size_t)g.n * (size_t)LOG_COLS;
    g.log = malloc(sizeof(double) * log_len);
    if (!g.log) fail("out of memory");
    for (size_t k = 0; k < log_len; k++) g.log[k] = NAN;
    g.draw_key = seed * 0x9E3779B97F4A7C15ULL + 0x2545F4914F6CDD1DULL;
    g.rng_where = g.draw_key ^ 0xD1B54A32D192ED03ULL;
    for (int i = 0; i < g.n; i++) {
        load_board(&g.b[i], elves[i]);
        memcpy(g.b[i].x, net_x0[i], sizeof(double) * (size_t)net_n_state);
    }

    avr_cycle_count_t end = (avr_cycle_count_t)(seconds * F_CPU);
    clock_t wall0 = clock();
    for (avr_cycle_count_t now = QUANTUM; now <= end; now += QUANTUM) {
        for (int i = 0; i < g.n; i++) {
            board_t *b = &g.b[i];
            while (!b->crashed && b->avr->cycle < now) {
                int state = avr_run(b->avr);
                if (state == cpu_Done || state == cpu_Crashed) b->crashed = 1;
            }
        }
        hub(now);
    }
    double wall = (double)(clock() - wall0) / CLOCKS_PER_SEC;

    if (log_path) {
        FILE *f = fopen(log_path, "wb");
        if (!f) fail("cannot open --log");
        fwrite(g.log, sizeof(double), log_len, f);
        fclose(f);
    }
    printf("{\"sim_seconds\": %.6f, \"wall_seconds\": %.3f, \"n_ticks\": %ld, \"byte_cycles\": %llu, \"boards\": [",
           end / (double)F_CPU, wall, g.n_ticks, (unsigned long long)g.byte_cycles);
    for (int i = 0; i < g.n; i++) {
        board_t *b = &g.b[i];
        printf("%s{\"start_cycle\": %llu, \"crashed\": %d, \"sensor_sent\": %ld, \"sensor_late\": %ld, "
               "\"tx_good\": %ld, \"tx_bad\": %ld, \"tx_overlong\": %ld, \"tx_backlog\": %ld, \"queue_full\": %ld, "
               "\"rx_bytes\": %ld",
               i ? ", " : "", (unsigned long long)b->start, b->crashed, b->sensor_sent, b->sensor_late,
               b->tx_good, b->tx_bad, b->tx_overlong, b->tx_backlog, b->queue_full, b->rx_bytes);
        print_counts("forwarded", b->fwd, net_deg[i]);
        print_counts("dropped", b->dropped, net_deg[i]);
        print_counts("corrupted", b->corrupted, net_deg[i]);
        printf(", \"x\": [");
        for (int j = 0; j < net_n_state; j++) {
            printf("%s", j ? ", " : "");
            print_double(b->x[j]);
        }
        printf("], \"dumps\": [");
        int first = 1;
        for (int d = 0; d < n_dumps; d++) {
            if ((int)dump_board[d] != i) continue;
            printf("%s\"", first ? "" : ", ");
            first = 0;
            for (unsigned j = 0; j < dump_len[d]; j++) printf("%02x", b->avr->data[dump_addr[d] + j]);
            printf("\"");
        }
        printf("]}");
    }
    printf("]}\n");
    return 0;
}
