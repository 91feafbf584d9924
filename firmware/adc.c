#include <avr/io.h>

#include "adc.h"
#include "lnoc_io.h"   /* LNOC_IO_ADC_MASK: the I/O map's analog inputs */

#if LNOC_IO_ADC_MASK   /* compiled in only when the I/O map has an analog input */

void adc_init(uint8_t channel_mask)
{
    DIDR0 = channel_mask & 0x3Fu;
    ADMUX = _BV(REFS0);
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
}

uint16_t adc_read(uint8_t channel)
{
    ADMUX = (uint8_t)(_BV(REFS0) | (channel & 0x0Fu));
    ADCSRA |= _BV(ADSC);
    while (ADCSRA & _BV(ADSC)) { }
    return ADC;
}

#endif
