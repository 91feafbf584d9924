/* Telemetry of the firmware: the generated packer (<model>_telemetry.h/.c from
 * lnoc_codegen.telemetry, docs/telemetry.md: COBS, CRC, schema id) and the status bits.
 * The frame's fields are the controller's own signals (lnoc_codegen/telemetry/rig.py); the
 * runtime fills the firmware's counters and flags, the generated adapter (lnoc_io.c) the
 * signals, the runtime the estimates.  The bit positions come from the packer, whose schema
 * takes them from lnoc_codegen.telemetry.FLAG_BITS, their one definition. */
#ifndef LNOC_TELEMETRY_H
#define LNOC_TELEMETRY_H
#include <stddef.h>
#include <stdint.h>

#include "model.h"
#include LNOC_STR(LNOC_TELEMETRY_HEADER)   /* -DLNOC_TELEMETRY_HEADER=mymodel_telemetry.h */

#define TLM_(suffix) LNOC_CAT(LNOC_MODEL, LNOC_CAT(_telemetry, suffix))    /* TLM_(_pack) */
#define TLMU_(suffix) MU_(LNOC_CAT(_TELEMETRY, suffix))                    /* TLMU_(_FRAME_MAX) */
typedef TLM_(_sample_t) lnoc_telemetry_sample_t;
#define TELEMETRY_FRAME_MAX TLMU_(_FRAME_MAX)

#define LNOC_FLAG_RUNNING TLMU_(_FLAGS_RUNNING)                   /* first valid step done, actuators enabled */
#define LNOC_FLAG_SATURATED TLMU_(_FLAGS_SATURATED)               /* this step's u was saturated */
#define LNOC_FLAG_FAULT_NONFINITE TLMU_(_FLAGS_FAULT_NONFINITE)   /* latched: a NaN/inf u */
#define LNOC_FLAG_FAULT_STALL TLMU_(_FLAGS_FAULT_STALL)           /* latched: no encoder edge under drive */
#define LNOC_FLAG_ENCODER_ERROR TLMU_(_FLAGS_ENCODER_ERROR)       /* latched: illegal quadrature transitions
                                                                     above the rate limit */
#define LNOC_FLAG_TX_DROPPED TLMU_(_FLAGS_TX_DROPPED)             /* sticky: a frame did not fit the ring */
#define LNOC_FLAG_WDT_RESET TLMU_(_FLAGS_WDT_RESET)               /* the last reset was a watchdog reset */
#define LNOC_FLAG_FAULT_OVERRUN TLMU_(_FLAGS_FAULT_OVERRUN)       /* latched: LNOC_OVERRUN_FAULT_N consecutive
                                                                     overruns, controller step no longer run */
/* A latched fault puts every actuator to its safe value until reset. */
#define LNOC_FAULTS (LNOC_FLAG_FAULT_NONFINITE | LNOC_FLAG_FAULT_STALL | LNOC_FLAG_ENCODER_ERROR | LNOC_FLAG_FAULT_OVERRUN)

#endif
