/* COBS, CRC, frame assembly and the parameter frame's checks: see wire.h.  No register, no
 * interrupt, no allocation: the same file runs on the AVR and, fuzzed, on the host. */
#include <string.h>

#include "wire.h"

#ifdef __AVR__
#include <util/crc16.h>
#define WIRE_CRC_UPDATE(crc, b) _crc_xmodem_update((crc), (b))   /* poly 0x1021 MSB-first */
#else
static uint16_t crc_update(uint16_t crc, uint8_t b)
{
    crc ^= (uint16_t)((uint16_t)b << 8);
    for (uint8_t k = 0; k < 8u; k++) crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    return crc;
}
#define WIRE_CRC_UPDATE(crc, b) crc_update((crc), (b))
#endif

uint16_t wire_crc16(const uint8_t *p, uint8_t n)
{
    uint16_t crc = 0xFFFFu;
    for (; n != 0u; n--) crc = WIRE_CRC_UPDATE(crc, *p++);
    return crc;
}

uint8_t wire_cobs_encode(const uint8_t *src, uint8_t n, uint8_t *dst)
{
    if (n > WIRE_PAYLOAD_MAX) return 0;
    /* out <= i + 1 < 255 throughout: no block reaches 254 bytes, so no 0xFF code */
    uint8_t code_pos = 0, out = 1, code = 1;
    for (uint8_t i = 0; i != n; i++) {
        if (src[i] == 0u) {
            dst[code_pos] = code;
            code_pos = out++;
            code = 1;
        } else {
            dst[out++] = src[i];
            code++;
        }
    }
    dst[code_pos] = code;
    dst[out++] = 0u;
    return out;
}

uint8_t wire_cobs_decode(uint8_t *buf, uint8_t n)
{
    /* The bound is checked in 16 bits: in + code cannot wrap there (in <= n <= 255, code <= 255),
     * and once it holds, every index below stays under n <= 255 and fits its byte.  out <= in - 1
     * after each code byte, so the in-place copy writes only where it has already read. */
    uint8_t in = 0, out = 0;
    while (in < n) {
        uint8_t code = buf[in];
        if (code == 0u || (uint16_t)in + code > n) return WIRE_COBS_BAD;
        uint8_t end = (uint8_t)(in + code);
        while (++in != end) {
            if (buf[in] == 0u) return WIRE_COBS_BAD;
            buf[out++] = buf[in];
        }
        if (code != 0xFFu && in < n) buf[out++] = 0u;
    }
    return out;
}

/* Header offsets of the decoded parameter frame. */
enum { P_VERSION = 0, P_SCHEMA = 1, P_KIND = 3, P_REQUEST = 4, P_COUNT = 5, P_FIELDS = 6 };
#define P_FIELD_LEN 5u   /* id u8, value f32 */

uint8_t wire_param_take(uint8_t *frame, uint8_t n, uint16_t schema_id, uint8_t n_tunables, uint8_t *values,
                        uint8_t *request)
{
    uint8_t len = wire_cobs_decode(frame, n);
    if (len == WIRE_COBS_BAD || len < P_FIELDS + 2u) return PARAM_REJ_FRAME;
    uint16_t crc = wire_crc16(frame, (uint8_t)(len - 2u));
    if ((uint8_t)(crc & 0xFFu) != frame[len - 2u] || (uint8_t)(crc >> 8) != frame[len - 1u]) return PARAM_REJ_CRC;
    uint16_t count = frame[P_COUNT];
    if (frame[P_VERSION] != WIRE_PARAM_VERSION || frame[P_KIND] != WIRE_PARAM_KIND || count == 0u
        || count > n_tunables || len != P_FIELDS + P_FIELD_LEN * count + 2u)
        return PARAM_REJ_FRAME;
    if ((uint16_t)(frame[P_SCHEMA] | ((uint16_t)frame[P_SCHEMA + 1u] << 8)) != schema_id) return PARAM_REJ_SCHEMA;
    /* every id first: nothing is written for a frame refused */
    for (uint16_t k = 0; k < count; k++) {
        if (frame[P_FIELDS + P_FIELD_LEN * k] >= n_tunables) return PARAM_REJ_FIELD;
    }
    for (uint16_t k = 0; k < count; k++) {
        const uint8_t *field = &frame[P_FIELDS + P_FIELD_LEN * k];
        memcpy(values + 4u * (uint16_t)field[0], field + 1, 4u);
    }
    *request = frame[P_REQUEST];
    return WIRE_PARAM_OK;
}
