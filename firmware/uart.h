/* UART0, 8N1.  Transmission is interrupt-driven from a ring buffer and never blocks. */
#ifndef LNOC_UART_H
#define LNOC_UART_H
#include <stddef.h>
#include <stdint.h>

void uart_init(uint32_t baud);
/* Queues all n bytes or none; returns 1 if queued, 0 if they did not fit. */
uint8_t uart_write(const uint8_t *data, size_t n);
/* Bytes the transmit ring can take now. */
uint8_t uart_free(void);
/* The control step runs with transmission paused: the byte in UDR0 and the one in the
 * shift register still go out (two bytes of the ~5 a period needs), the rest between
 * steps, so the step itself takes no UART interrupts. */
void uart_tx_pause(void);
void uart_tx_resume(void);
/* Non-blocking receive (replay build): returns -1 when nothing is waiting. */
int16_t uart_getc(void);

#endif
