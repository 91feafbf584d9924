/* The ADC, single conversions against AVcc at 125 kHz (prescaler 128: 13 ADC clocks,
 * ~1,700 CPU cycles a conversion).  Blocking: the adapter reads its channels at the
 * start of the step, so the sample is taken at the tick, not a period before. */
#ifndef LNOC_ADC_H
#define LNOC_ADC_H
#include <stdint.h>

void adc_init(uint8_t channel_mask);   /* bit k: A<k> is an analog input (its digital buffer off) */
uint16_t adc_read(uint8_t channel);    /* 0..1023 */

#endif
