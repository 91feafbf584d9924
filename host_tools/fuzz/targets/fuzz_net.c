/* firmware/agent/net.c (on wire.c): the boards' network frames.  Any bytes through net_rx_byte: a
 * frame is taken only when an independent decode finds its COBS, length, version and CRC right, and
 * then holds exactly its bytes; net_encode -> net_rx_byte gives back the frame.  The receive buffer
 * is the net_rx_t's own (NET_WIRE_MAX bytes), here allocated alone so that ASan sees past it.
 * NET_N_IN / NET_N_OUT come from the net_config.h of the build (host_tools/fuzz/build.py: a small
 * and the largest frame). */
#include "fuzz_common.h"
#include "net.h"

static uint8_t reference(const uint8_t *line, size_t n, int over, uint8_t *body, long *len)
{
    if (over) return NET_RX_BAD;
    *len = ref_cobs_decode(line, n, body);
    if (*len < (long)NET_SENSOR_LEN || body[0] != NET_VERSION) return NET_RX_BAD;
    long want = body[1] == NET_SOURCE_SENSOR ? NET_SENSOR_LEN : NET_AGENT_LEN;
    if (*len != want) return NET_RX_BAD;
    uint16_t crc = ref_crc16(body, (size_t)*len - 2u);
    if (body[*len - 2] != (crc & 0xFFu) || body[*len - 1] != (crc >> 8)) return NET_RX_BAD;
    return NET_RX_FRAME;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    net_rx_t *rx = (net_rx_t *)malloc(sizeof *rx);
    CHECK(rx != NULL);
    memset(rx, 0, sizeof *rx);
    uint8_t line[NET_WIRE_MAX], body[NET_WIRE_MAX];
    size_t line_n = 0;
    int over = 0;
    for (size_t i = 0; i < size; i++) {
        net_frame_t f;
        memset(&f, 0xEE, sizeof f);
        uint8_t r = net_rx_byte(rx, data[i], &f);
        if (data[i] != 0u) {
            if (line_n < sizeof line) line[line_n++] = data[i];
            else over = 1;
            CHECK(r == NET_RX_NONE);
            continue;
        }
        if (line_n == 0 && !over) {
            CHECK(r == NET_RX_NONE);
            continue;
        }
        long len = 0;
        uint8_t want = reference(line, line_n, over, body, &len);
        CHECK(r == want);
        reached(r == NET_RX_FRAME ? 0 : 1, r == NET_RX_FRAME ? "taken" : "refused");
        if (r == NET_RX_FRAME) {
            CHECK(f.source == body[1] && f.tick == (uint16_t)(body[2] | (body[3] << 8)));
            CHECK(memcmp(f.in, body + NET_HEADER_LEN, 4u * NET_N_IN) == 0);
            if (f.source != NET_SOURCE_SENSOR) CHECK(memcmp(f.out, body + NET_HEADER_LEN + 4u * NET_N_IN, 4u * NET_N_OUT) == 0);
        }
        line_n = 0;
        over = 0;
    }
    free(rx);

    /* the input as a frame: encode, then decode it back */
    net_frame_t f, g;
    memset(&f, 0, sizeof f);
    size_t take = size < sizeof f.in + sizeof f.out + 3u ? size : sizeof f.in + sizeof f.out + 3u;
    uint8_t raw[sizeof f.in + sizeof f.out + 3u];
    memset(raw, 0, sizeof raw);
    memcpy(raw, data, take);
    f.source = raw[0] % 4u;
    f.tick = (uint16_t)(raw[1] | (raw[2] << 8));
    memcpy(f.in, raw + 3, sizeof f.in);
    memcpy(f.out, raw + 3 + sizeof f.in, sizeof f.out);
    uint8_t *wire = (uint8_t *)malloc(NET_WIRE_MAX);
    CHECK(wire != NULL);
    uint8_t n = net_encode(&f, wire);
    CHECK(n >= 2u && n <= NET_WIRE_MAX && wire[n - 1u] == 0u && memchr(wire, 0, n - 1u) == NULL);
    net_rx_t rx2;
    memset(&rx2, 0, sizeof rx2);
    uint8_t r = NET_RX_NONE;
    for (uint8_t i = 0; i < n; i++) r = net_rx_byte(&rx2, wire[i], &g);
    reached(2, "encoded_and_taken");
    CHECK(r == NET_RX_FRAME && g.source == f.source && g.tick == f.tick && memcmp(g.in, f.in, sizeof f.in) == 0);
    if (f.source != NET_SOURCE_SENSOR) CHECK(memcmp(g.out, f.out, sizeof f.out) == 0);
    free(wire);
    return 0;
}
