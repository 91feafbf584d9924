/* Host stand-in for avr-libc's <avr/io.h> (tests/firmware_host.py): the ATmega328P registers the
 * firmware's and the adapter's C touch, as plain bytes (avr_host.c) a test reads and writes through
 * ctypes, and their bit numbers as in the datasheet.  Enough to run the register logic, not a chip. */
#ifndef LNOC_AVR_HOST_IO_H
#define LNOC_AVR_HOST_IO_H
#include <stdint.h>

#define AVR_HOST_REGS(X) \
    X(PINB) X(DDRB) X(PORTB) X(PINC) X(DDRC) X(PORTC) X(PIND) X(DDRD) X(PORTD) \
    X(TCCR0A) X(TCCR0B) X(OCR0A) X(OCR0B) X(EICRA) X(EIFR) X(EIMSK) X(SREG) \
    X(UCSR0A) X(UCSR0B) X(UCSR0C) X(UDR0) X(ADMUX) X(ADCSRA) X(ADCSRB) X(DIDR0)
#define AVR_HOST_DECLARE(r) extern volatile uint8_t r;
AVR_HOST_REGS(AVR_HOST_DECLARE)
extern volatile uint16_t UBRR0, ADC;

#define _BV(bit) (1u << (bit))
#define PB0 0
#define PB1 1
#define PB2 2
#define PB3 3
#define PB4 4
#define PB5 5
#define PC0 0
#define PC1 1
#define PC2 2
#define PC3 3
#define PC4 4
#define PC5 5
#define PD0 0
#define PD1 1
#define PD2 2
#define PD3 3
#define PD4 4
#define PD5 5
#define PD6 6
#define PD7 7
#define DDB0 0
#define DDB1 1
#define DDB2 2
#define DDB3 3
#define DDB4 4
#define DDB5 5
#define DDC0 0
#define DDC1 1
#define DDC2 2
#define DDC3 3
#define DDC4 4
#define DDC5 5
#define DDD0 0
#define DDD1 1
#define DDD2 2
#define DDD3 3
#define DDD4 4
#define DDD5 5
#define DDD6 6
#define DDD7 7
/* Timer0 */
#define WGM00 0
#define WGM01 1
#define COM0B0 4
#define COM0B1 5
#define COM0A0 6
#define COM0A1 7
#define CS00 0
#define CS01 1
#define CS02 2
/* external interrupts */
#define ISC00 0
#define ISC10 2
#define INTF0 0
#define INTF1 1
#define INT0 0
#define INT1 1
/* USART0 */
#define U2X0 1
#define UCSZ00 1
#define UCSZ01 2
#define TXEN0 3
#define RXEN0 4
#define UDRIE0 5
#define TXCIE0 6
#define RXCIE0 7
/* ADC */
#define REFS0 6
#define ADEN 7
#define ADSC 6
#define ADPS0 0
#define ADPS1 1
#define ADPS2 2
#endif
