/* Bench build: force-included (-include) into every file, so the generated step's
 * LNOC_BLOCK_HOOK(id) reads Timer1.  Each hook charges the cycles since the previous
 * hook to the previous block; block ids are assumed to be small integers
 * (< LNOC_BENCH_BLOCKS) as the generated enum gives them. */
#ifndef LNOC_BENCH_HOOK_H
#define LNOC_BENCH_HOOK_H
#include <avr/io.h>
#include <stdint.h>

#define LNOC_BENCH_BLOCKS 8
extern uint16_t lnoc_bench_cycles[LNOC_BENCH_BLOCKS];
extern uint16_t lnoc_bench_t;
extern uint8_t lnoc_bench_id;

static inline __attribute__((always_inline)) void lnoc_bench_mark(unsigned id)
{
    uint16_t now = TCNT1;
    if (lnoc_bench_id < LNOC_BENCH_BLOCKS) lnoc_bench_cycles[lnoc_bench_id] += (uint16_t)(now - lnoc_bench_t);
    lnoc_bench_id = (uint8_t)id;
    lnoc_bench_t = TCNT1;   /* the hook's own cost is not charged to the next block */
}
void bench_begin(void);

#define LNOC_BLOCK_HOOK(id) lnoc_bench_mark((unsigned)(id))
#endif
