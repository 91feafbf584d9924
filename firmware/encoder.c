/* Quadrature decoding: both channels interrupt on any change (ISC = 01), and one
 * 16-entry table maps (previous AB, current AB) to -1, 0 or +1.  Gray sequence for
 * forward rotation: AB = 00 -> 10 -> 11 -> 01 -> 00 (A leads B). */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "config.h"
#include "encoder.h"
#include "lnoc_io.h"   /* LNOC_ENC_A_BIT, LNOC_ENC_B_BIT: the I/O map's pins (generated) */
#include "model.h"

#if LNOC_IO_ENCODER   /* compiled in only when the I/O map has an encoder (its ISRs would stay linked) */

static volatile int32_t count;
volatile uint16_t encoder_illegal;   /* extern: the tick interrupt reads it (encoder.h) */
static volatile uint16_t edges;
static uint8_t last_ab;

/* index = prev_ab << 2 | ab, with ab = A << 1 | B; 2 = illegal (both changed). */
static const int8_t step_table[16] = {
    /* prev 00 */ 0, -1, +1, 2,
    /* prev 01 */ +1, 0, 2, -1,
    /* prev 10 */ -1, 2, 0, +1,
    /* prev 11 */ 2, +1, -1, 0,
};

static inline uint8_t read_ab(void)
{
    uint8_t pins = PIND;
    return (uint8_t)((((pins >> LNOC_ENC_A_BIT) & 1u) << 1) | ((pins >> LNOC_ENC_B_BIT) & 1u));
}

static inline void decode(void)
{
    uint8_t ab = read_ab();
    int8_t d = step_table[(uint8_t)(last_ab << 2) | ab];
    last_ab = ab;
    if (d == 2) {
        encoder_illegal++;
    } else if (d != 0) {
        count += d;
        edges++;
    }
}

ISR(INT0_vect) { decode(); }
/* the same handler for both channels: an alias, not a second ISR that calls the
 * first (which cost 12 extra push/pop pairs on every B edge) */
ISR(INT1_vect, ISR_ALIASOF(INT0_vect));

void encoder_init(void)
{
    DDRD &= (uint8_t)~(_BV(LNOC_ENC_A_BIT) | _BV(LNOC_ENC_B_BIT));
#if LNOC_ENC_PULLUPS
    PORTD |= _BV(LNOC_ENC_A_BIT) | _BV(LNOC_ENC_B_BIT);
#else
    PORTD &= (uint8_t)~(_BV(LNOC_ENC_A_BIT) | _BV(LNOC_ENC_B_BIT));
#endif
    last_ab = read_ab();
    EICRA = _BV(ISC00) | _BV(ISC10);                  /* any logical change */
    EIFR = _BV(INTF0) | _BV(INTF1);
    EIMSK = _BV(INT0) | _BV(INT1);
}

int32_t encoder_count(void)
{
    int32_t c;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { c = count; }
    return c;
}

uint16_t encoder_errors(void)
{
    uint16_t e;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { e = encoder_illegal; }
    return e;
}

uint16_t encoder_edges(void)
{
    uint16_t e;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { e = edges; }
    return e;
}

/* Encoder error rate, a leaky bucket: each illegal transition adds ENC_WINDOW_TICKS, each
 * tick drains LNOC_ENC_ERR_FAULT_N, and more than ENC_BUCKET_LIMIT latches the fault: a
 * burst of more than N errors, or more than N per window sustained.  16-bit, so that the
 * tick interrupt stays short. */
/* the window in periods (the exact period of lnoc_io.h), at least one */
#define ENC_WINDOW_TICKS_ ((LNOC_ENC_ERR_WINDOW_MS * (F_CPU / 1000UL) + LNOC_TICK_PERIOD_CYCLES / 2u) / LNOC_TICK_PERIOD_CYCLES)
#define ENC_WINDOW_TICKS ((uint16_t)(ENC_WINDOW_TICKS_ ? ENC_WINDOW_TICKS_ : 1u))
#define ENC_BUCKET_LIMIT ((uint16_t)(LNOC_ENC_ERR_FAULT_N * ENC_WINDOW_TICKS))
_Static_assert((LNOC_ENC_ERR_FAULT_N + 1UL) * (ENC_WINDOW_TICKS_ ? ENC_WINDOW_TICKS_ : 1UL)
               < 65535u, "LNOC_ENC_ERR_FAULT_N x LNOC_ENC_ERR_WINDOW_MS in ticks must stay below 65,535");
#if LNOC_ENC_ERR_FAULT_N < 1 || LNOC_ENC_ERR_WINDOW_MS < 1
#error "LNOC_ENC_ERR_FAULT_N and LNOC_ENC_ERR_WINDOW_MS must be >= 1"
#endif

uint8_t encoder_tick(void)
{
    static uint16_t bucket, seen;
    uint8_t latch = 0;
    uint16_t e = encoder_illegal;
    if (e != seen) {
        uint16_t d = (uint16_t)(e - seen);
        if (d > LNOC_ENC_ERR_FAULT_N) d = LNOC_ENC_ERR_FAULT_N + 1;   /* enough to latch */
        uint16_t add = (uint16_t)(d * ENC_WINDOW_TICKS);
        seen = e;
        if (bucket > ENC_BUCKET_LIMIT || add > (uint16_t)(ENC_BUCKET_LIMIT - bucket)) {
            bucket = ENC_BUCKET_LIMIT + 1;
            latch = 1;
        } else {
            bucket += add;
        }
    }
    if (bucket) bucket = bucket > LNOC_ENC_ERR_FAULT_N ? (uint16_t)(bucket - LNOC_ENC_ERR_FAULT_N) : 0;
    return latch;
}

#endif
