/* UART0, 8N1.  Transmission is interrupt-driven from a ring buffer and never blocks. */
#ifndef LNOC_UART_H
#define LNOC_UART_H
#include <stddef.h>
#include <stdint.h>

void uart_init(uint32_t baud);
/* Queues all n bytes or none; returns 1 if queued, 0 if they did not fit. */
uint8_t uart_write(const uint8_t *data, size_t n);
/* Non-blocking receive (replay build): returns -1 when nothing is waiting. */
int16_t uart_getc(void);

#endif
