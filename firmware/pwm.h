/* Timer0 fast PWM (mode 3, TOP = 0xFF) on its two outputs, OC0A = PD6 [D6] and
 * OC0B = PD5 [D5]: the only timer outputs the runtime leaves free (Timer2 is the tick,
 * Timer1 the cycle counter).  A value of 0 disconnects the output and holds the pin
 * low: fast PWM with OCR0x = 0 would still emit a one-count pulse per period (the same
 * reason analogWrite(pin, 0) does a digitalWrite).  Inline and register-only, so that an
 * interrupt handler can use them. */
#ifndef LNOC_PWM_H
#define LNOC_PWM_H
#include <avr/io.h>
#include <stdint.h>

#if LNOC_PWM_PRESCALER == 1
#define LNOC_PWM_CS _BV(CS00)
#elif LNOC_PWM_PRESCALER == 8
#define LNOC_PWM_CS _BV(CS01)
#elif LNOC_PWM_PRESCALER == 64
#define LNOC_PWM_CS (_BV(CS01) | _BV(CS00))
#elif LNOC_PWM_PRESCALER == 256
#define LNOC_PWM_CS _BV(CS02)
#elif LNOC_PWM_PRESCALER == 1024
#define LNOC_PWM_CS (_BV(CS02) | _BV(CS00))
#else
#error "LNOC_PWM_PRESCALER (from the I/O map's pwm_hz) must be 1, 8, 64, 256 or 1024"
#endif

static inline void pwm_init(void)
{
    TCCR0A = _BV(WGM01) | _BV(WGM00);
    TCCR0B = LNOC_PWM_CS;
}

__attribute__((always_inline)) static inline void pwm_write_a(uint8_t value)   /* D6 */
{
    if (value == 0) {
        TCCR0A &= (uint8_t)~(_BV(COM0A1) | _BV(COM0A0));
        PORTD &= (uint8_t)~_BV(PD6);
        OCR0A = 0;
    } else {
        OCR0A = value;
        TCCR0A |= _BV(COM0A1);
    }
}

__attribute__((always_inline)) static inline void pwm_write_b(uint8_t value)   /* D5 */
{
    if (value == 0) {
        TCCR0A &= (uint8_t)~(_BV(COM0B1) | _BV(COM0B0));
        PORTD &= (uint8_t)~_BV(PD5);
        OCR0B = 0;
    } else {
        OCR0B = value;
        TCCR0A |= _BV(COM0B1);
    }
}

#endif
