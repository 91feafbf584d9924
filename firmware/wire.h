/* The code every byte of a serial line reaches, in C that compiles for the AVR and for the host
 * (docs/telemetry.md, "The wire, fuzzed"): COBS, CRC-16/CCITT-FALSE, frame assembly from a byte
 * stream, and the parameter-write frame's checks and field writes (firmware/params.c, docs/tuning.md).
 * firmware/agent/net.c frames the boards' network with the same functions.
 *
 * Every index a received byte can move is bounded against its buffer's length in 16-bit
 * arithmetic (a buffer here is at most 255 bytes, so no sum of two indices wraps); the host
 * build is fuzzed under AddressSanitizer and UndefinedBehaviorSanitizer (host_tools/fuzz,
 * `lnoc fuzz`), each buffer allocated at exactly the length it is given. */
#ifndef LNOC_WIRE_H
#define LNOC_WIRE_H
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* CRC-16/CCITT-FALSE (poly 0x1021, from 0xFFFF) of p[0..n). */
uint16_t wire_crc16(const uint8_t *p, uint8_t n);

/* COBS (0x00 the delimiter).  The longest payload encode takes: its encoding and the delimiter
 * then fit 255 bytes, and no block reaches the 0xFF code. */
#define WIRE_PAYLOAD_MAX 253u
/* COBS-encodes src[0..n) into dst and appends the 0x00 delimiter; dst holds n + 2 bytes.
 * Returns the bytes written (n + 2), or 0 when n > WIRE_PAYLOAD_MAX (nothing written). */
uint8_t wire_cobs_encode(const uint8_t *src, uint8_t n, uint8_t *dst);

#define WIRE_COBS_BAD 0xFFu
/* Decodes the n bytes between two delimiters in place (the decoded bytes never overtake the
 * encoded ones still to be read).  Returns the decoded length (at most n - 1), or WIRE_COBS_BAD
 * for a zero byte or a code that runs past the end: lnoc_codegen/telemetry/cobs.py's decode. */
uint8_t wire_cobs_decode(uint8_t *buf, uint8_t n);

/* Frame assembly, a byte at a time, into a buffer of `cap` bytes the caller owns. */
typedef struct {
    uint8_t n;          /* bytes of the frame so far */
    uint8_t overflow;   /* the frame ran past cap: its bytes beyond were dropped */
} wire_rx_t;
enum { WIRE_RX_NONE = 0, WIRE_RX_FRAME = 1, WIRE_RX_OVERFLOW = 2 };
/* WIRE_RX_FRAME at a delimiter: buf[0..*len) holds the (still encoded) frame; WIRE_RX_OVERFLOW:
 * the delimited frame was longer than cap (dropped); WIRE_RX_NONE otherwise (back-to-back
 * delimiters included).  buf is written only below cap.  Inline: one call site a receiver, and a
 * byte's cost (the boards' flash is tight). */
static inline uint8_t wire_rx_byte(wire_rx_t *rx, uint8_t *buf, uint8_t cap, uint8_t byte, uint8_t *len)
{
    if (byte != 0u) {
        if (rx->n < cap) buf[rx->n++] = byte;
        else rx->overflow = 1;
        return WIRE_RX_NONE;
    }
    uint8_t n = rx->n, over = rx->overflow;
    rx->n = 0;
    rx->overflow = 0;
    if (over) return WIRE_RX_OVERFLOW;
    if (n == 0u) return WIRE_RX_NONE;   /* back-to-back delimiters: nothing between them */
    *len = n;
    return WIRE_RX_FRAME;
}

/* A parameter-write frame (params.h):
 *   COBS( [version u8 = 1][schema id u16][kind u8 = 'P'][request id u8][n u8]
 *         n x ([tunable id u8][value f32]) [CRC-16/CCITT-FALSE u16] ) 0x00
 * Refusal reasons, in the order the checks run (the telemetry's param_rej_* counters). */
enum { PARAM_REJ_CRC, PARAM_REJ_FRAME, PARAM_REJ_SCHEMA, PARAM_REJ_FIELD, PARAM_REJ_VALUE, PARAM_REJ_OVERFLOW,
       PARAM_N_REJ };
#define WIRE_PARAM_OK 0xFFu
#define WIRE_PARAM_VERSION 1u
#define WIRE_PARAM_KIND 0x50u                                   /* 'P' */
#define WIRE_PARAM_MAX_TUNABLES 48u                             /* the encoded frame then fits 255 bytes */
#define WIRE_PARAM_FRAME_MAX(n_tunables) (10u + 5u * (n_tunables))   /* encoded, delimiter not counted */
/* Decodes the n bytes of a delimited frame in place and checks them: COBS and length, CRC, version,
 * kind, count, schema id, every tunable id below n_tunables.  All good: writes each value into
 * values[4 * id ..] (n_tunables slots of 4 bytes, little-endian f32 as sent), the request id into
 * *request, and returns WIRE_PARAM_OK; else returns the PARAM_REJ_* reason and writes nothing.
 * The values' range and finiteness are the controller's (<model>_tune). */
uint8_t wire_param_take(uint8_t *frame, uint8_t n, uint16_t schema_id, uint8_t n_tunables, uint8_t *values,
                        uint8_t *request);

#ifdef __cplusplus
}
#endif
#endif
