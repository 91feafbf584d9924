/* Binary frame, little-endian: sync A5 5A, then the fields of telemetry_sample_t in
 * order, then CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over everything after
 * the sync bytes.  _crc_xmodem_update is that polynomial, unreflected. */
#include <string.h>
#include <util/crc16.h>

#include "telemetry.h"

static uint8_t *put(uint8_t *p, const void *v, size_t n)
{
    memcpy(p, v, n);   /* AVR is little-endian */
    return p + n;
}

size_t telemetry_pack(const telemetry_sample_t *s, uint8_t *out)
{
    uint8_t *p = out;
    *p++ = 0xA5;
    *p++ = 0x5A;
    p = put(p, &s->seq, 2);
    p = put(p, &s->tick, 4);
    p = put(p, &s->theta, 4);
    p = put(p, &s->theta_d, 4);
    p = put(p, &s->omega_e, 4);
    p = put(p, &s->u, 4);
    p = put(p, s->estimates, sizeof s->estimates);
    p = put(p, &s->cycles_last, 2);
    p = put(p, &s->cycles_max, 2);
    p = put(p, &s->overruns, 2);
    p = put(p, &s->dropped, 2);
    *p++ = s->flags;
    uint16_t crc = 0xFFFF;
    for (const uint8_t *q = out + 2; q < p; q++) crc = _crc_xmodem_update(crc, *q);
    *p++ = (uint8_t)(crc >> 8);   /* CRC big-endian, as CRC-16/CCITT-FALSE is usually sent */
    *p++ = (uint8_t)crc;
    return (size_t)(p - out);
}
