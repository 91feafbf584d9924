/* Host stand-in for <avr/interrupt.h>: an ISR is a plain function the test calls. */
#ifndef LNOC_AVR_HOST_INTERRUPT_H
#define LNOC_AVR_HOST_INTERRUPT_H
#define ISR_ALIASOF(v)
#define ISR(vector, ...) void vector(void)
#define sei()
#define cli()
#endif
