/* U2X0 is written before UBRR0 (simavr recomputes its baud rate on the UBRR write). */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>
#include <util/atomic.h>

#include "config.h"
#include "uart.h"

#if (LNOC_TX_RING_SIZE & (LNOC_TX_RING_SIZE - 1)) || LNOC_TX_RING_SIZE > 256
#error "LNOC_TX_RING_SIZE must be a power of two <= 256"
#endif
#define RX_RING_SIZE 64
#define TX_MASK ((uint8_t)(LNOC_TX_RING_SIZE - 1))
#define RX_MASK ((uint8_t)(RX_RING_SIZE - 1))

static uint8_t tx_buf[LNOC_TX_RING_SIZE];
static volatile uint8_t tx_head, tx_tail;  /* head: next write (main), tail: next send (ISR) */
#ifdef LNOC_UART_RX
static uint8_t rx_buf[RX_RING_SIZE];
static volatile uint8_t rx_head, rx_tail;
#endif

void uart_init(uint32_t baud)
{
    UCSR0A = _BV(U2X0);
    uint16_t ubrr = (uint16_t)((F_CPU / 8UL + baud / 2UL) / baud - 1UL);
    UBRR0 = ubrr;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
#ifdef LNOC_UART_RX
    UCSR0B = _BV(TXEN0) | _BV(RXEN0) | _BV(RXCIE0);
#else
    UCSR0B = _BV(TXEN0);
#endif
}

static volatile uint8_t tx_paused;

void uart_tx_pause(void)
{
    tx_paused = 1;
    UCSR0B &= (uint8_t)~_BV(UDRIE0);
}

void uart_tx_resume(void)
{
    tx_paused = 0;
    if (tx_tail != tx_head) UCSR0B |= _BV(UDRIE0);
}

uint8_t uart_write(const uint8_t *data, size_t n)
{
    uint8_t head = tx_head;
    uint8_t used = (uint8_t)(head - tx_tail) & TX_MASK;
    if (n > (size_t)(LNOC_TX_RING_SIZE - 1 - used)) return 0;
    size_t first = (size_t)(LNOC_TX_RING_SIZE - head);   /* up to the end of the buffer */
    if (first > n) first = n;
    memcpy(tx_buf + head, data, first);
    memcpy(tx_buf, data + first, n - first);
    tx_head = (uint8_t)(head + n) & TX_MASK;
    if (!tx_paused) UCSR0B |= _BV(UDRIE0);
    return 1;
}

uint8_t uart_free(void)
{
    return (uint8_t)(LNOC_TX_RING_SIZE - 1u - ((uint8_t)(tx_head - tx_tail) & TX_MASK));
}

ISR(USART_UDRE_vect)
{
    uint8_t tail = tx_tail;
    if (tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tail];
    tx_tail = (uint8_t)(tail + 1) & TX_MASK;
}

#ifdef LNOC_UART_RX
ISR(USART_RX_vect)
{
    uint8_t c = UDR0;
    uint8_t next = (uint8_t)(rx_head + 1) & RX_MASK;
    if (next != rx_tail) {
        rx_buf[rx_head] = c;
        rx_head = next;
    }
}

int16_t uart_getc(void)
{
    int16_t c = -1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (rx_tail != rx_head) {
            c = rx_buf[rx_tail];
            rx_tail = (uint8_t)(rx_tail + 1) & RX_MASK;
        }
    }
    return c;
}
#endif
