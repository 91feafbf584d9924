/* The generated telemetry packer (lnoc_codegen/telemetry/templates/telemetry.c.j2), emitted with
 * prefix fz for the schema of the build (host_tools/fuzz/build.py: the firmware's frame of a model
 * with tunables, and one past 254 payload bytes, so that COBS's 0xFF blocks are packed), in its
 * memcpy layout or (-DLNOC_TELEMETRY_PORTABLE_LAYOUT) field by field.  Any sample and sequence
 * number: the frame written into a buffer of exactly FZ_TELEMETRY_FRAME_MAX bytes is at most that
 * long, ends in its only 0x00, and decodes to the header, the sample's bytes and their CRC; a
 * buffer one byte short is refused with nothing written. */
#include "fuzz_common.h"
#include "fz_telemetry.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_telemetry_sample_t s;
    uint8_t raw[sizeof s + 2u];
    memset(raw, 0, sizeof raw);
    memcpy(raw, data, size < sizeof raw ? size : sizeof raw);
    uint16_t seq = (uint16_t)(raw[0] | (raw[1] << 8));
    memcpy(&s, raw + 2, sizeof s);

    uint8_t *out = (uint8_t *)malloc(FZ_TELEMETRY_FRAME_MAX);
    CHECK(out != NULL);
    size_t n = fz_telemetry_pack(&s, seq, out, FZ_TELEMETRY_FRAME_MAX);
    reached(0, "packed");
    CHECK(n >= 2u && n <= FZ_TELEMETRY_FRAME_MAX && out[n - 1u] == 0u && memchr(out, 0, n - 1u) == NULL);
    uint8_t *body = (uint8_t *)malloc(FZ_TELEMETRY_FRAME_MAX);
    CHECK(body != NULL);
    long len = ref_cobs_decode(out, n - 1u, body);
    CHECK(len == (long)FZ_TELEMETRY_PAYLOAD_LEN);
    CHECK(body[0] == FZ_TELEMETRY_VERSION && body[1] == (FZ_TELEMETRY_SCHEMA_ID & 0xFFu)
          && body[2] == (FZ_TELEMETRY_SCHEMA_ID >> 8) && body[3] == (seq & 0xFFu) && body[4] == (seq >> 8));
    CHECK(memcmp(body + 5, raw + 2, sizeof s) == 0);   /* little-endian host: the struct is the wire layout */
    uint16_t crc = ref_crc16(body, (size_t)len - 2u);
    CHECK(body[len - 2] == (crc & 0xFFu) && body[len - 1] == (crc >> 8));
    free(body);
    free(out);

    uint8_t *short_out = (uint8_t *)malloc(FZ_TELEMETRY_FRAME_MAX - 1u);
    CHECK(short_out != NULL);
    memset(short_out, 0x77, FZ_TELEMETRY_FRAME_MAX - 1u);
    CHECK(fz_telemetry_pack(&s, seq, short_out, FZ_TELEMETRY_FRAME_MAX - 1u) == 0u);
    for (size_t i = 0; i < FZ_TELEMETRY_FRAME_MAX - 1u; i++) CHECK(short_out[i] == 0x77);
    free(short_out);
    return 0;
}
