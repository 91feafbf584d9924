#include <string.h>

#include "bench_hook.h"

uint16_t lnoc_bench_cycles[LNOC_BENCH_BLOCKS];
uint16_t lnoc_bench_t;
uint8_t lnoc_bench_id = 0xFF;

void bench_begin(void)
{
    memset(lnoc_bench_cycles, 0, sizeof lnoc_bench_cycles);
    lnoc_bench_id = 0xFF;
}
