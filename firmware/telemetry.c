/* Adapter from the firmware's sample to the generated packer (docs/telemetry.md):
 * COBS([version][schema id][seq][fields][CRC-16/CCITT-FALSE]) 0x00.
 * For MODEL=dc_motor this calls dc_motor_telemetry_pack(&t, seq, out, cap). */
#include "telemetry.h"

#define TLM_(suffix) LNOC_CAT(LNOC_MODEL, LNOC_CAT(_telemetry, suffix))   /* dc_motor_telemetry_pack */

size_t telemetry_pack(const telemetry_sample_t *s, uint8_t *out)
{
    TLM_(_sample_t) t;
    t.tick = s->tick;
    t.theta = s->theta;
    t.theta_d = s->theta_d;
    t.omega_e = s->omega_e;
    t.u = s->u;
    unsigned k = 0;
#define TELEMETRY_COPY_(field) t.field = s->estimates[k++];
    MU_(_ESTIMATES)(TELEMETRY_COPY_)
#undef TELEMETRY_COPY_
    (void)k;
    t.cycles_last = s->cycles_last;
    t.cycles_max = s->cycles_max;
    t.overruns = s->overruns;
    t.dropped_frames = s->dropped;
    t.flags = s->flags;
    return TLM_(_pack)(&t, s->seq, out, TELEMETRY_FRAME_MAX);
}
