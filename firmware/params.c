/* Parameter writes over the UART's receive side: see params.h and docs/tuning.md.  The bytes
 * are framed, decoded and checked by wire.c (platform-independent, fuzzed on the host); this
 * file holds the receive ring and hands a checked set to the controller. */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "lnoc_io.h"   /* LNOC_N_TUNABLES: the model's tunables (generated) */

#if LNOC_N_TUNABLES   /* compiled in only when the model has tunables */
#include "params.h"
#include "telemetry.h"
#include "wire.h"

#define RX_SIZE 64u          /* receive ring, a power of two */
#define RX_MASK (RX_SIZE - 1u)
#define FRAME_MAX WIRE_PARAM_FRAME_MAX(LNOC_N_TUNABLES)   /* COBS-encoded, without the delimiter */

#if LNOC_N_TUNABLES > WIRE_PARAM_MAX_TUNABLES
#error "at most WIRE_PARAM_MAX_TUNABLES tunables: a parameter frame must fit 255 bytes"
#endif
/* the frame's values are f32, written by id into the tunables struct: it must be that array */
typedef char params_tunables_are_f32s[(sizeof(M_(_tunables_t)) == 4u * LNOC_N_TUNABLES && sizeof(LNOC_REAL) == 4u)
                                      ? 1 : -1];

params_stats_t lnoc_params;
static uint8_t rx[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
/* Bit p: bytes were lost (the ring full) right after the byte at ring position p, so the frame
 * that byte starts or continues is incomplete: refused as overflow at its delimiter. */
static volatile uint8_t rx_lost_after[RX_SIZE / 8u];
static uint8_t frame[FRAME_MAX];
static wire_rx_t assembly;

ISR(USART_RX_vect)
{
    uint8_t c = UDR0;
    uint8_t head = rx_head & RX_MASK;   /* masked at each use: in the ring whatever the RAM holds */
    uint8_t next = (uint8_t)(head + 1u) & RX_MASK;
    if (next != (rx_tail & RX_MASK)) {
        rx[head] = c;
        rx_head = next;
    } else {
        uint8_t newest = (uint8_t)(head - 1u) & RX_MASK;   /* the ring is full: that byte is in it */
        rx_lost_after[newest >> 3] |= (uint8_t)(1u << (newest & 7u));
    }
}

static void refuse(uint8_t reason)
{
    if (lnoc_params.rejected[reason] != 0xFFFFu) lnoc_params.rejected[reason]++;
}

void params_init(void)
{
    UCSR0B |= (uint8_t)(_BV(RXEN0) | _BV(RXCIE0));
}

uint8_t params_poll(model_state_t *state, uint32_t tick)
{
    /* Bounded work a call, whatever arrives: at most RX_SIZE bytes (the ring) through the
     * assembler, so at most RX_SIZE + FRAME_MAX bytes decoded, and at most one set applied. */
    for (uint8_t budget = RX_SIZE; budget; budget--) {
        uint8_t tail = rx_tail & RX_MASK;
        if (tail == (rx_head & RX_MASK)) break;
        uint8_t c = rx[tail];
        uint8_t bit = (uint8_t)(1u << (tail & 7u)), lost = 0;
        if (rx_lost_after[tail >> 3] & bit) {
            lost = 1;
            cli();   /* the interrupt may mark another bit of this byte */
            rx_lost_after[tail >> 3] &= (uint8_t)~bit;
            sei();
        }
        rx_tail = (uint8_t)(tail + 1u) & RX_MASK;
        uint8_t n = 0;
        uint8_t got = wire_rx_byte(&assembly, frame, (uint8_t)FRAME_MAX, c, &n);
        if (lost) assembly.overflow = 1;   /* bytes after this one are gone */
        if (got == WIRE_RX_NONE) continue;
        if (got == WIRE_RX_OVERFLOW) {
            refuse(PARAM_REJ_OVERFLOW);
            continue;
        }
        M_(_tunables_t) t;
        M_(_get_tunables)(state, &t);
        uint8_t request = 0;
        uint8_t verdict = wire_param_take(frame, n, (uint16_t)TLMU_(_SCHEMA_ID), LNOC_N_TUNABLES, (uint8_t *)&t,
                                          &request);
        if (verdict == WIRE_PARAM_OK && M_(_tune)(state, &t) != 0u) verdict = PARAM_REJ_VALUE;   /* not finite or
                                                                             out of range: nothing changed */
        if (verdict != WIRE_PARAM_OK) {
            refuse(verdict);
            continue;
        }
        lnoc_params.revision++;
        lnoc_params.last_request = request;
        lnoc_params.applied_tick = tick;
        return 1;                        /* at most one frame a call */
    }
    return 0;
}
#endif
