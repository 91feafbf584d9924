/* Telemetry sample and its wire frame (layout in docs/firmware.md).
 * The packer is the only code that knows the framing: replacing it (COBS, a generated
 * packer) means replacing telemetry.c and TELEMETRY_FRAME_MAX, nothing else. */
#ifndef LNOC_TELEMETRY_H
#define LNOC_TELEMETRY_H
#include <stddef.h>
#include <stdint.h>

#include "model.h"

#define TELEMETRY_COUNT_ONE_(field) +1
#define TELEMETRY_N_ESTIMATES (0 MU_(_ESTIMATES)(TELEMETRY_COUNT_ONE_))

/* Status flags (byte `flags`). */
enum {
    TLM_FLAG_RUNNING = 1u << 0,    /* first valid step done, motor enabled */
    TLM_FLAG_SATURATED = 1u << 1,  /* this step's u was saturated */
    TLM_FLAG_FAULT_NONFINITE = 1u << 2,  /* latched: a NaN/inf u, motor held at 0 V */
    TLM_FLAG_FAULT_STALL = 1u << 3,      /* latched: no encoder edge under drive, motor held at 0 V */
    TLM_FLAG_ENCODER_ERROR = 1u << 4,    /* sticky: an illegal quadrature transition was seen */
    TLM_FLAG_TX_DROPPED = 1u << 5,       /* sticky: a frame did not fit the ring buffer */
    TLM_FLAG_WDT_RESET = 1u << 6,        /* the last reset was a watchdog reset */
};

typedef struct {
    uint16_t seq;          /* frame counter, wraps */
    uint32_t tick;         /* timer period of the sampled step, 0 = first (at h after start):
                              with no overruns it equals the step counter */
    float theta;           /* measured angle, rad */
    float theta_d;         /* reference y_d, rad */
    float omega_e;         /* differentiator output, rad/s */
    float u;               /* applied voltage, V (0 when faulted) */
    float estimates[TELEMETRY_N_ESTIMATES];
    uint16_t cycles_last;  /* CPU cycles of the last step */
    uint16_t cycles_max;   /* since boot */
    uint16_t overruns;     /* since boot, saturating */
    uint16_t dropped;      /* frames that did not fit the TX ring, saturating */
    uint8_t flags;
} telemetry_sample_t;

#define TELEMETRY_FRAME_MAX (2 + 2 + 4 + 4 * 4 + 4 * TELEMETRY_N_ESTIMATES + 4 * 2 + 1 + 2)

/* Writes the frame for *s into out (at least TELEMETRY_FRAME_MAX bytes); returns its length. */
size_t telemetry_pack(const telemetry_sample_t *s, uint8_t *out);

#endif
