/* Frame encoding and decoding of the agent network (net.h), for the boards and for the harness's
 * hub (host_tools/pil/network/net_pil.c compiles this file too): a consensus agent's and a
 * manipulator board's alike, their sizes from net_config.h.  A single-byte error in a frame
 * changes its CRC; a frame is used only after its COBS, length, version and CRC check out. */
#include <string.h>

#include "net.h"

#ifdef __AVR__
#include <util/crc16.h>
#define NET_CRC_UPDATE(crc, b) _crc_xmodem_update((crc), (b))
#else
static uint16_t crc_update(uint16_t crc, uint8_t b)
{
    crc ^= (uint16_t)((uint16_t)b << 8);
    for (uint8_t k = 0; k < 8; k++) crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    return crc;
}
#define NET_CRC_UPDATE(crc, b) crc_update((crc), (b))
#endif

static uint16_t crc16(const uint8_t *p, uint8_t n)
{
    uint16_t crc = 0xFFFFu;   /* CRC-16/CCITT-FALSE: the xmodem update from 0xFFFF */
    while (n--) crc = NET_CRC_UPDATE(crc, *p++);
    return crc;
}

/* Payloads are shorter than 254 bytes: one COBS block per zero byte, no 0xFF codes. */
static uint8_t cobs_encode(const uint8_t *src, uint8_t n, uint8_t *dst)
{
    uint8_t code_pos = 0, out = 1, code = 1;
    for (uint8_t i = 0; i < n; i++) {
        if (src[i] == 0) {
            dst[code_pos] = code;
            code_pos = out++;
            code = 1;
        } else {
            dst[out++] = src[i];
            code++;
        }
    }
    dst[code_pos] = code;
    dst[out++] = 0;
    return out;
}

uint8_t net_encode(const net_frame_t *f, uint8_t *wire)
{
    uint8_t p[NET_AGENT_LEN];
    uint8_t n = f->source == NET_SOURCE_SENSOR ? NET_SENSOR_LEN : NET_AGENT_LEN;
    p[0] = NET_VERSION;
    p[1] = f->source;
    p[2] = (uint8_t)(f->tick & 0xFFu);
    p[3] = (uint8_t)(f->tick >> 8);
    memcpy(p + NET_HEADER_LEN, f->in, 4u * NET_N_IN);   /* little-endian IEEE 754, on the AVR and the host */
    if (f->source != NET_SOURCE_SENSOR) memcpy(p + NET_HEADER_LEN + 4u * NET_N_IN, f->out, 4u * NET_N_OUT);
    uint16_t crc = crc16(p, (uint8_t)(n - 2u));
    p[n - 2u] = (uint8_t)(crc & 0xFFu);
    p[n - 1u] = (uint8_t)(crc >> 8);
    return cobs_encode(p, n, wire);
}

/* In place: COBS-decoded payload length, or 0 for a malformed block. */
static uint8_t cobs_decode(uint8_t *b, uint8_t n)
{
    uint8_t i = 0, out = 0;
    while (i < n) {
        uint8_t code = b[i];
        if (code == 0 || (uint16_t)i + code > n) return 0;
        for (uint8_t k = 1; k < code; k++) b[out++] = b[i + k];
        i = (uint8_t)(i + code);
        if (i < n) b[out++] = 0;
    }
    return out;
}

static uint8_t parse(uint8_t *b, uint8_t n, net_frame_t *f)
{
    uint8_t len = cobs_decode(b, n);
    if (len < NET_SENSOR_LEN || b[0] != NET_VERSION) return NET_RX_BAD;
    uint8_t want = b[1] == NET_SOURCE_SENSOR ? NET_SENSOR_LEN : NET_AGENT_LEN;
    if (len != want) return NET_RX_BAD;
    uint16_t crc = crc16(b, (uint8_t)(len - 2u));
    if ((uint8_t)(crc & 0xFFu) != b[len - 2u] || (uint8_t)(crc >> 8) != b[len - 1u]) return NET_RX_BAD;
    f->source = b[1];
    f->tick = (uint16_t)(b[2] | ((uint16_t)b[3] << 8));
    memcpy(f->in, b + NET_HEADER_LEN, 4u * NET_N_IN);
    if (f->source != NET_SOURCE_SENSOR) memcpy(f->out, b + NET_HEADER_LEN + 4u * NET_N_IN, 4u * NET_N_OUT);
    return NET_RX_FRAME;
}

uint8_t net_rx_byte(net_rx_t *rx, uint8_t byte, net_frame_t *f)
{
    if (byte != 0) {
        if (rx->n < sizeof rx->buf) rx->buf[rx->n++] = byte;
        else rx->overflow = 1;
        return NET_RX_NONE;
    }
    uint8_t n = rx->n, over = rx->overflow;
    rx->n = rx->overflow = 0;
    if (n == 0) return NET_RX_NONE;   /* back-to-back delimiters: nothing between them */
    return over ? NET_RX_BAD : parse(rx->buf, n, f);
}
