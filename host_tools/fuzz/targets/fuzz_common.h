/* Shared by the fuzz targets (host_tools/fuzz): a property that fails aborts, which libFuzzer
 * reports as a crash with the input that did it.  Buffers are malloc'd at exactly the length
 * the code under test is told, so AddressSanitizer sees a byte written past them. */
#ifndef LNOC_FUZZ_COMMON_H
#define LNOC_FUZZ_COMMON_H
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHECK(cond)                                                                  \
    do {                                                                             \
        if (!(cond)) {                                                               \
            fprintf(stderr, "lnoc fuzz: property failed: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
            abort();                                                                 \
        }                                                                            \
    } while (0)

/* What the inputs reached, printed at exit ("lnoc fuzz: reached name=count ..."), so that a run
 * shows its inputs got past the CRC to the deep checks. */
#define REACHED_MAX 8
static const char *reached_name[REACHED_MAX];
static unsigned long reached_count[REACHED_MAX];
static inline void reached(int k, const char *name)
{
    reached_name[k] = name;
    reached_count[k]++;
}
__attribute__((destructor)) static void print_reached(void)
{
    fprintf(stderr, "lnoc fuzz: reached");
    for (int k = 0; k < REACHED_MAX; k++) if (reached_name[k]) fprintf(stderr, " %s=%lu", reached_name[k], reached_count[k]);
    fprintf(stderr, "\n");
}

static inline uint8_t *exact_copy(const uint8_t *data, size_t n)
{
    uint8_t *p = (uint8_t *)malloc(n ? n : 1);
    CHECK(p != NULL);
    if (n) memcpy(p, data, n);
    return p;
}

/* CRC-16/CCITT-FALSE, bit by bit: the reference the targets check the firmware's against. */
static inline uint16_t ref_crc16(const uint8_t *p, size_t n)
{
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < n; i++) {
        crc ^= (uint16_t)((uint16_t)p[i] << 8);
        for (int k = 0; k < 8; k++) crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

/* COBS decode into a separate buffer of any length (lnoc_codegen/telemetry/cobs.py's decode):
 * returns the decoded length, or -1 for a zero byte or a code past the end. */
static inline long ref_cobs_decode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t i = 0, o = 0;
    while (i < n) {
        size_t code = in[i];
        if (code == 0 || i + code > n) return -1;
        for (size_t k = i + 1; k < i + code; k++) {
            if (in[k] == 0) return -1;
            out[o++] = in[k];
        }
        i += code;
        if (code != 0xFF && i < n) out[o++] = 0;
    }
    return (long)o;
}

#endif
