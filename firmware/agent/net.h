/* The boards' frames (docs/network-pil.md): COBS(payload) 0x00, payload =
 * [version][source][tick u16][NET_N_IN floats: what the board measured][NET_N_OUT floats: its outputs,
 * board frames only][CRC-16/CCITT-FALSE], little-endian, the telemetry's framing and CRC.  Source 0
 * is the harness's sensor frame (the board's measured inputs sampled for one tick: a consensus
 * agent's x, x', .., a manipulator's theta and r), 1..n a board's frame (what it measured at that
 * tick and the outputs it applies: a consensus agent's u, a manipulator's u and r_d).  The sizes
 * come from the generated net_config.h. */
#ifndef LNOC_NET_H
#define LNOC_NET_H
#include <stdint.h>

#include "net_config.h"
#include "wire.h"

#define NET_SOURCE_SENSOR 0u
#define NET_HEADER_LEN 4u                                   /* version, source, tick */
#define NET_SENSOR_LEN (NET_HEADER_LEN + 4u * NET_N_IN + 2u)
#define NET_AGENT_LEN (NET_SENSOR_LEN + 4u * NET_N_OUT)
#define NET_WIRE_MAX (NET_AGENT_LEN + 2u)                   /* COBS code byte + delimiter */
#if NET_AGENT_LEN > WIRE_PAYLOAD_MAX
#error "a frame's payload must stay within WIRE_PAYLOAD_MAX (253) bytes"
#endif

typedef struct {
    uint8_t source;
    uint16_t tick;
    float in[NET_N_IN];
    float out[NET_N_OUT];   /* board frames only */
} net_frame_t;

/* Bytes of the complete frame on the wire (COBS + delimiter) into `wire`; returns its length. */
uint8_t net_encode(const net_frame_t *f, uint8_t *wire);

/* Frame assembly from received bytes, one at a time. */
typedef struct {
    uint8_t buf[NET_WIRE_MAX];
    wire_rx_t assembly;
} net_rx_t;

enum { NET_RX_NONE = 0, NET_RX_FRAME = 1, NET_RX_BAD = 2 };
/* NET_RX_FRAME: *f holds a frame whose COBS, length, version and CRC were right;
 * NET_RX_BAD: a delimited frame failed one of them (counted by the caller, not used). */
uint8_t net_rx_byte(net_rx_t *rx, uint8_t byte, net_frame_t *f);

#endif
