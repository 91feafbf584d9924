/* Frame encoding and decoding of the agent network (net.h), for the boards and for the harness's
 * hub (host_tools/pil/network/net_pil.c compiles this file too): a consensus agent's and a
 * manipulator board's alike, their sizes from net_config.h.  COBS, CRC and the frame assembly are
 * firmware/wire.c's (fuzzed on the host, `lnoc fuzz`).  A single-byte error in a frame changes
 * its CRC; a frame is used only after its COBS, length, version and CRC check out. */
#include <string.h>

#include "net.h"
#include "wire.h"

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
    uint16_t crc = wire_crc16(p, (uint8_t)(n - 2u));
    p[n - 2u] = (uint8_t)(crc & 0xFFu);
    p[n - 1u] = (uint8_t)(crc >> 8);
    return wire_cobs_encode(p, n, wire);
}

static uint8_t parse(uint8_t *b, uint8_t n, net_frame_t *f)
{
    uint8_t len = wire_cobs_decode(b, n);   /* WIRE_COBS_BAD (0xFF) is no frame's length: refused below */
    if (len < NET_SENSOR_LEN || b[0] != NET_VERSION) return NET_RX_BAD;
    uint8_t want = b[1] == NET_SOURCE_SENSOR ? NET_SENSOR_LEN : NET_AGENT_LEN;
    if (len != want) return NET_RX_BAD;
    uint16_t crc = wire_crc16(b, (uint8_t)(len - 2u));
    if ((uint8_t)(crc & 0xFFu) != b[len - 2u] || (uint8_t)(crc >> 8) != b[len - 1u]) return NET_RX_BAD;
    f->source = b[1];
    f->tick = (uint16_t)(b[2] | ((uint16_t)b[3] << 8));
    memcpy(f->in, b + NET_HEADER_LEN, 4u * NET_N_IN);
    if (f->source != NET_SOURCE_SENSOR) memcpy(f->out, b + NET_HEADER_LEN + 4u * NET_N_IN, 4u * NET_N_OUT);
    return NET_RX_FRAME;
}

uint8_t net_rx_byte(net_rx_t *rx, uint8_t byte, net_frame_t *f)
{
    uint8_t n = 0;
    uint8_t got = wire_rx_byte(&rx->assembly, rx->buf, (uint8_t)sizeof rx->buf, byte, &n);
    if (got == WIRE_RX_NONE) return NET_RX_NONE;
    return got == WIRE_RX_OVERFLOW ? NET_RX_BAD : parse(rx->buf, n, f);
}
