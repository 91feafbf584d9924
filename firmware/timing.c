/* Timer1 and Timer2 are configured (compare value, interrupt mask) before the clock
 * select bits, so the first compare match comes one period after start. */
#include <avr/io.h>

#include "timing.h"

uint8_t cycles_init(void)
{
    TCCR1A = 0;
    TCCR1B = 0;
    TCNT1 = 0;
    TCCR1B = _BV(CS10);
    uint16_t a = TCNT1;
    uint16_t b = TCNT1;
    return (uint8_t)(b - a);
}

void tick_start(uint8_t clock_select, uint8_t top)
{
    TCCR2A = _BV(WGM21);             /* CTC, TOP = OCR2A */
    TCCR2B = 0;
    TCNT2 = 0;
    OCR2A = top;
    TIFR2 = _BV(OCF2A);
    TIMSK2 = _BV(OCIE2A);
    TCCR2B = clock_select;           /* CS22..0: 1..7 = prescaler 1, 8, 32, 64, 128, 256, 1024 */
}

uint8_t tick_init(uint32_t period_cycles)
{
    static const uint16_t prescalers[] = {1, 8, 32, 64, 128, 256, 1024};
    for (uint8_t i = 0; i < sizeof prescalers / sizeof prescalers[0]; i++) {
        uint32_t counts = period_cycles / prescalers[i];
        if (counts <= 256 && counts * prescalers[i] == period_cycles) {
            tick_start((uint8_t)(i + 1), (uint8_t)(counts - 1));   /* CS22..0 = 1..7 in the order of the table */
            return 1;
        }
    }
    return 0;
}
