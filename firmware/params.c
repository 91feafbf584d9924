/* Parameter writes over the UART's receive side: see params.h and docs/tuning.md. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>
#include <util/crc16.h>

#include "lnoc_io.h"   /* LNOC_N_TUNABLES: the model's tunables (generated) */

#if LNOC_N_TUNABLES   /* compiled in only when the model has tunables */
#include "params.h"
#include "telemetry.h"

#define RX_SIZE 64u          /* receive ring, a power of two */
#define FRAME_MAX (8u + 5u * LNOC_N_TUNABLES + 2u)   /* COBS-encoded, without the delimiter */
#define PARAM_KIND 0x50u     /* 'P' */
#define PARAM_VERSION 1u

params_stats_t lnoc_params;
static uint8_t rx[RX_SIZE];
static volatile uint8_t rx_head, rx_tail, rx_lost;
static uint8_t frame[FRAME_MAX], frame_len, frame_too_long;

ISR(USART_RX_vect)
{
    uint8_t c = UDR0;
    uint8_t next = (uint8_t)(rx_head + 1u) & (RX_SIZE - 1u);
    if (next != rx_tail) {
        rx[rx_head] = c;
        rx_head = next;
    } else {
        rx_lost = 1;   /* the frame in progress is incomplete: refused as overflow at its end */
    }
}

static void refuse(uint8_t reason)
{
    if (lnoc_params.rejected[reason] != 0xFFFFu) lnoc_params.rejected[reason]++;
}

/* COBS decode in place; returns the decoded length, or 0xFF when the encoding is broken. */
static uint8_t cobs_decode(uint8_t *buf, uint8_t n)
{
    uint8_t in = 0, out = 0;
    while (in < n) {
        uint8_t code = buf[in++];
        if (code == 0u || (uint8_t)(in + code - 1u) > n) return 0xFFu;
        for (uint8_t k = 1; k < code; k++) buf[out++] = buf[in++];
        if (code != 0xFFu && in < n) buf[out++] = 0u;
    }
    return out;
}

static void take(model_state_t *state, uint8_t n)
{
    uint8_t len = cobs_decode(frame, n);
    if (len == 0xFFu || len < 8u) {
        refuse(PARAM_REJ_FRAME);
        return;
    }
    uint16_t crc = 0xFFFFu;
    for (uint8_t k = 0; k < (uint8_t)(len - 2u); k++) crc = _crc_xmodem_update(crc, frame[k]);
    if ((uint8_t)(crc & 0xFFu) != frame[len - 2u] || (uint8_t)(crc >> 8) != frame[len - 1u]) {
        refuse(PARAM_REJ_CRC);
        return;
    }
    uint8_t count = frame[5];
    if (frame[0] != PARAM_VERSION || frame[3] != PARAM_KIND || count == 0u || count > LNOC_N_TUNABLES
        || len != (uint8_t)(6u + 5u * count + 2u)) {
        refuse(PARAM_REJ_FRAME);
        return;
    }
    if ((uint16_t)(frame[1] | ((uint16_t)frame[2] << 8)) != (uint16_t)TLMU_(_SCHEMA_ID)) {
        refuse(PARAM_REJ_SCHEMA);
        return;
    }
    M_(_tunables_t) t;
    M_(_get_tunables)(state, &t);
    for (uint8_t k = 0; k < count; k++) {
        uint8_t id = frame[6u + 5u * k];
        if (id >= LNOC_N_TUNABLES) {
            refuse(PARAM_REJ_FIELD);
            return;
        }
        memcpy((uint8_t *)&t + (uint16_t)id * sizeof(LNOC_REAL), &frame[7u + 5u * k], sizeof(LNOC_REAL));
    }
    if (M_(_tune)(state, &t) != 0u) {    /* not finite or out of range: nothing changed */
        refuse(PARAM_REJ_VALUE);
        return;
    }
    lnoc_params.revision++;
    lnoc_params.last_request = frame[4];
}

void params_init(void)
{
    UCSR0B |= (uint8_t)(_BV(RXEN0) | _BV(RXCIE0));
}

uint8_t params_poll(model_state_t *state, uint32_t tick)
{
    uint8_t budget = RX_SIZE;
    while (budget-- && rx_tail != rx_head) {
        uint8_t c = rx[rx_tail];
        rx_tail = (uint8_t)(rx_tail + 1u) & (RX_SIZE - 1u);
        if (c != 0u) {
            if (frame_len < FRAME_MAX) frame[frame_len++] = c;
            else frame_too_long = 1;
            continue;
        }
        uint8_t n = frame_len, lost = rx_lost || frame_too_long;
        frame_len = 0;
        frame_too_long = 0;
        rx_lost = 0;
        if (n == 0u) continue;           /* back-to-back delimiters */
        if (lost) {
            refuse(PARAM_REJ_OVERFLOW);
            return 0;
        }
        uint16_t before = lnoc_params.revision;
        take(state, n);
        if (lnoc_params.revision == before) return 0;
        lnoc_params.applied_tick = tick;
        return 1;                        /* at most one frame a call */
    }
    return 0;
}
#endif
