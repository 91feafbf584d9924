/* Quadrature encoder on INT0/INT1 (D2/D3) with 4x decoding: a driver the generated adapter
 * (lnoc_io.c) uses when the I/O map has an Encoder. */
#ifndef LNOC_ENCODER_H
#define LNOC_ENCODER_H
#include <stdint.h>

void encoder_init(void);
/* Position in counts (atomic copy), and the number of illegal transitions seen
 * (both channels changed between two interrupts: noise or a missed edge). */
int32_t encoder_count(void);
uint16_t encoder_errors(void);
/* The same counter, for an interrupt handler (handlers do not nest, so a plain read is
 * atomic there); wraps. */
extern volatile uint16_t encoder_illegal;
/* Number of valid edges since boot, wraps; used by the stall detector. */
uint16_t encoder_edges(void);
/* From the tick interrupt, once a period: rates the illegal transitions (leaky bucket,
 * config.h LNOC_ENC_ERR_*); returns 1 when the encoder fault must latch. */
uint8_t encoder_tick(void);

#endif
