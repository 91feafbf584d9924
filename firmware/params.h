/* Parameter writes over the UART's receive side (docs/tuning.md): the host (lnoc tune) sends
 *
 *   COBS( [version u8 = 1][schema id u16][kind u8 = 'P'][request id u8][n u8]
 *         n x ([tunable id u8][value f32]) [CRC-16/CCITT-FALSE u16] ) 0x00
 *
 * (little-endian, the telemetry's framing, the telemetry schema's id; decoded and checked by
 * wire.c, fuzzed on the host).  params_poll, called by
 * the main loop between two steps, decodes what the receive ring holds; a frame whose every
 * check passes is applied at once with <model>_tune (range and finiteness checked again there,
 * all or nothing), the revision counts up and telemetry carries it with the request id; any
 * other frame is refused and counted by reason.  The step never sees a partial set: frames
 * that arrive while it runs wait in the ring. */
#ifndef LNOC_PARAMS_H
#define LNOC_PARAMS_H
#include <stdint.h>

#include "model.h"
#include "wire.h"   /* PARAM_REJ_*: the refusal reasons */

typedef struct {
    uint16_t revision;               /* parameter sets applied since boot */
    uint8_t last_request;            /* request id of the last set applied */
    uint16_t rejected[PARAM_N_REJ];  /* refused frames by reason, saturating */
    uint32_t applied_tick;           /* control period of the last set applied (the runtime's tick) */
} params_stats_t;

extern params_stats_t lnoc_params;

void params_init(void);   /* enables the UART's receiver and its interrupt */

/* Decodes the bytes received so far; refuses (and counts) any number of frames and applies at
 * most one a call (returns 1 when it applied one; `tick` is recorded with it).  Bounded: at most
 * the receive ring's 64 bytes a call, whatever they are. */
uint8_t params_poll(model_state_t *state, uint32_t tick);

#endif
