/* wire.c's COBS and CRC on any bytes: the in-place decode never touches a byte outside the n it
 * is given and agrees with a reference decoder; encode -> decode is the identity; the CRC is the
 * reference's. */
#include "fuzz_common.h"
#include "wire.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > 255) size = 255;   /* the firmware's buffers are at most 255 bytes */
    uint8_t n = (uint8_t)size;

    uint8_t *buf = exact_copy(data, n);
    uint8_t ref[256];
    long want = ref_cobs_decode(data, n, ref);
    uint8_t got = wire_cobs_decode(buf, n);
    reached(want < 0 ? 0 : 1, want < 0 ? "malformed" : "decoded");
    if (want < 0) {
        CHECK(got == WIRE_COBS_BAD);
    } else {
        CHECK(got != WIRE_COBS_BAD && got == want && (n == 0 || got < n));
        CHECK(memcmp(buf, ref, got) == 0);
    }
    free(buf);

    CHECK(wire_crc16(data, n) == ref_crc16(data, n));

    uint8_t m = n > WIRE_PAYLOAD_MAX ? (uint8_t)WIRE_PAYLOAD_MAX : n;
    uint8_t *enc = (uint8_t *)malloc((size_t)m + 2u);
    CHECK(enc != NULL);
    uint8_t w = wire_cobs_encode(data, m, enc);
    CHECK(w == m + 2u && enc[w - 1u] == 0u && memchr(enc, 0, w - 1u) == NULL);
    CHECK(wire_cobs_decode(enc, (uint8_t)(w - 1u)) == m && memcmp(enc, data, m) == 0);
    free(enc);
    if (n > WIRE_PAYLOAD_MAX) {
        uint8_t dummy[1];
        CHECK(wire_cobs_encode(data, n, dummy) == 0);   /* refused, nothing written */
    }
    return 0;
}
