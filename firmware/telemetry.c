/* Binary frame, little-endian: sync A5 5A, then the fields of telemetry_sample_t in
 * order, then CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, big-endian) over everything
 * after the sync bytes.  On avr-gcc the struct has no padding and the AVR is
 * little-endian, so the body is one copy of the struct; the static assertion below
 * keeps that true.  The CRC is table-driven from flash (~15 cycles a byte, against
 * ~25 for the bitwise _crc_xmodem_update). */
#include <avr/pgmspace.h>
#include <string.h>

#include "telemetry.h"

typedef char telemetry_body_is_the_struct[sizeof(telemetry_sample_t) == TELEMETRY_FRAME_MAX - 4 ? 1 : -1];

static const uint16_t crc_table[256] PROGMEM = {
#define C1(c) (((c) & 0x8000u) ? (uint16_t)(((c) << 1) ^ 0x1021u) : (uint16_t)((c) << 1))
#define C8(c) C1(C1(C1(C1(C1(C1(C1(C1((uint16_t)((c) << 8)))))))))
#define R4(b) C8(b), C8(b + 1), C8(b + 2), C8(b + 3)
#define R16(b) R4(b), R4(b + 4), R4(b + 8), R4(b + 12)
    R16(0), R16(16), R16(32), R16(48), R16(64), R16(80), R16(96), R16(112),
    R16(128), R16(144), R16(160), R16(176), R16(192), R16(208), R16(224), R16(240),
#undef R16
#undef R4
#undef C8
#undef C1
};

size_t telemetry_pack(const telemetry_sample_t *s, uint8_t *out)
{
    out[0] = 0xA5;
    out[1] = 0x5A;
    memcpy(out + 2, s, sizeof *s);
    uint16_t crc = 0xFFFF;
    const uint8_t *end = out + 2 + sizeof *s;
    for (const uint8_t *q = out + 2; q < end; q++)
        crc = (uint16_t)(crc << 8) ^ pgm_read_word(&crc_table[(uint8_t)(crc >> 8) ^ *q]);
    out[2 + sizeof *s] = (uint8_t)(crc >> 8);
    out[3 + sizeof *s] = (uint8_t)crc;
    return 4 + sizeof *s;
}
