/* firmware/params.c's path through wire.c: bytes -> frame assembly -> decode and checks -> field
 * writes, for 1..WIRE_PARAM_MAX_TUNABLES tunables.  The frame buffer (FRAME_MAX bytes) and the
 * values (4 bytes a tunable) are allocated at exactly their size.  Every delimited frame's verdict
 * is the one an independent re-implementation of docs/tuning.md's checks gives, a refused frame
 * writes nothing, and an accepted one writes exactly its fields.
 *
 * Input: [n_tunables selector][mode][schema id lo, hi] then, by mode bit 0:
 *   0: the bytes of the line, as received;
 *   1: frame payloads (no CRC), each [len][len bytes], given a correct CRC (unless mode bit 1),
 *      version, kind, schema and count (by mode bits 2, 3, 4), COBS-encoded and delimited: the deep checks. */
#include "fuzz_common.h"
#include "wire.h"

#define SLOT 4u

typedef struct {
    uint8_t n_tunables;
    uint16_t schema;
    uint8_t *frame;     /* FRAME_MAX bytes */
    uint8_t *values;    /* 4 * n_tunables bytes */
    wire_rx_t rx;
    uint8_t line[260];  /* the frame's bytes as received, for the reference */
    size_t line_n;
    int line_over;
} ctx_t;

/* docs/tuning.md's checks, in the firmware's order, on the received bytes: the expected verdict. */
static uint8_t reference_verdict(const ctx_t *c, uint8_t *body, long *body_len)
{
    long len = ref_cobs_decode(c->line, c->line_n, body);
    *body_len = len;
    if (len < 8) return PARAM_REJ_FRAME;
    uint16_t crc = ref_crc16(body, (size_t)len - 2u);
    if (body[len - 2] != (crc & 0xFFu) || body[len - 1] != (crc >> 8)) return PARAM_REJ_CRC;
    long count = body[5];
    if (body[0] != 1u || body[3] != 0x50u || count == 0 || count > c->n_tunables || len != 8 + 5 * count)
        return PARAM_REJ_FRAME;
    if ((uint16_t)(body[1] | (body[2] << 8)) != c->schema) return PARAM_REJ_SCHEMA;
    for (long k = 0; k < count; k++) if (body[6 + 5 * k] >= c->n_tunables) return PARAM_REJ_FIELD;
    return WIRE_PARAM_OK;
}

static void on_frame(ctx_t *c, uint8_t n)
{
    const size_t vbytes = SLOT * c->n_tunables;
    uint8_t before[SLOT * WIRE_PARAM_MAX_TUNABLES], body[260];
    memset(c->values, 0xA5, vbytes);
    memcpy(before, c->values, vbytes);
    long body_len;
    CHECK(n == c->line_n);
    uint8_t want = reference_verdict(c, body, &body_len);
    uint8_t request = 0x5A;
    uint8_t got = wire_param_take(c->frame, n, c->schema, c->n_tunables, c->values, &request);
    CHECK(got == want);
    static const char *const names[] = {"crc", "frame", "schema", "field", "value", "overflow"};
    reached(got == WIRE_PARAM_OK ? 6 : got, got == WIRE_PARAM_OK ? "accepted" : names[got]);
    if (got != WIRE_PARAM_OK) {
        CHECK(memcmp(c->values, before, vbytes) == 0 && request == 0x5A);
        return;
    }
    CHECK(request == body[4]);
    uint8_t expect[SLOT * WIRE_PARAM_MAX_TUNABLES];
    memcpy(expect, before, vbytes);
    for (long k = 0; k < body[5]; k++) memcpy(expect + SLOT * body[6 + 5 * k], body + 7 + 5 * k, SLOT);
    CHECK(memcmp(c->values, expect, vbytes) == 0);
}

static void feed(ctx_t *c, uint8_t byte)
{
    uint8_t n = 0;
    uint8_t r = wire_rx_byte(&c->rx, c->frame, (uint8_t)WIRE_PARAM_FRAME_MAX(c->n_tunables), byte, &n);
    if (byte != 0u) {
        if (c->line_n < WIRE_PARAM_FRAME_MAX(c->n_tunables)) c->line[c->line_n++] = byte;
        else c->line_over = 1;
        CHECK(r == WIRE_RX_NONE);
        return;
    }
    if (c->line_over) {
        CHECK(r == WIRE_RX_OVERFLOW);
        reached(PARAM_REJ_OVERFLOW, "overflow");
    }
    else if (c->line_n == 0) CHECK(r == WIRE_RX_NONE);
    else {
        CHECK(r == WIRE_RX_FRAME);
        on_frame(c, n);
    }
    c->line_n = 0;
    c->line_over = 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 4) return 0;
    ctx_t c;
    memset(&c, 0, sizeof c);
    c.n_tunables = (uint8_t)(1u + data[0] % WIRE_PARAM_MAX_TUNABLES);
    uint8_t mode = data[1];
    c.schema = (uint16_t)(data[2] | (data[3] << 8));
    c.frame = (uint8_t *)malloc(WIRE_PARAM_FRAME_MAX(c.n_tunables));
    c.values = (uint8_t *)malloc(SLOT * c.n_tunables);
    CHECK(c.frame && c.values);
    data += 4;
    size -= 4;
    if (!(mode & 1u)) {
        for (size_t i = 0; i < size; i++) feed(&c, data[i]);
    } else {
        while (size) {
            uint8_t len = data[0], p[WIRE_PAYLOAD_MAX], wire[WIRE_PAYLOAD_MAX + 2u];
            data++;
            size--;
            if (len > size) len = (uint8_t)size;
            if (len > WIRE_PAYLOAD_MAX - 2u) len = WIRE_PAYLOAD_MAX - 2u;
            memcpy(p, data, len);
            data += len;
            size -= len;
            if ((mode & 4u) && len >= 6) {   /* a plausible header: deeper than the version check */
                p[0] = 1u;
                p[3] = 0x50u;
            }
            if ((mode & 8u) && len >= 3) {
                p[1] = (uint8_t)(c.schema & 0xFFu);
                p[2] = (uint8_t)(c.schema >> 8);
            }
            if ((mode & 16u) && len >= 11) p[5] = (uint8_t)((len - 6u) / 5u);   /* a count that can fit */
            uint8_t plen = len;
            if (!(mode & 2u)) {
                uint16_t crc = ref_crc16(p, len);
                p[plen++] = (uint8_t)(crc & 0xFFu);
                p[plen++] = (uint8_t)(crc >> 8);
            }
            uint8_t w = wire_cobs_encode(p, plen, wire);
            CHECK(w == plen + 2u);
            for (uint8_t i = 0; i < w; i++) feed(&c, wire[i]);
        }
    }
    free(c.frame);
    free(c.values);
    return 0;
}
