/* The registers of avr/io.h as bytes, and what a test calls (tests/firmware_host.py) to drive the
 * firmware's C on the host: the adapter's write and lock (lnoc_io.h), the tick interrupt's encoder
 * rating (encoder.c), the UART's transmit ring and its interrupt (uart.c). */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* The adapter clears interrupts with inline "cli" (lnoc_io.h): a privileged instruction on x86.
 * Assembler macros of those names shadow the instructions in this translation unit. */
__asm__(".macro cli\n.endm\n.macro sei\n.endm\n");

#include <avr/interrupt.h>
#include <avr/io.h>

#include "config.h"
#include "lnoc_io.h"
#include "uart.h"

#define AVR_HOST_DEFINE(r) volatile uint8_t r;
AVR_HOST_REGS(AVR_HOST_DEFINE)
volatile uint16_t UBRR0, ADC;

void host_io_init(void) { lnoc_io_init(); }
void host_io_lock(void) { lnoc_io_lock(); }

void host_io_write(float u)
{
    model_outputs_t out;
    memset(&out, 0, sizeof out);
    out.u = u;   /* the actuator of the models the tests build: u */
    lnoc_io_write(&out);
}

/* The firmware's constants the tests need, as the firmware has them (config.h, the model's h). */
const uint16_t host_tx_ring_size = LNOC_TX_RING_SIZE;
const uint16_t host_enc_fault_n = LNOC_ENC_ERR_FAULT_N;
const uint16_t host_enc_window_ticks = (uint16_t)(LNOC_ENC_ERR_WINDOW_MS * 1e-3 / MU_(_H_SECONDS) + 0.5);

#if LNOC_IO_ENCODER
extern volatile uint16_t encoder_illegal;
void host_encoder_errors_add(uint16_t n) { encoder_illegal = (uint16_t)(encoder_illegal + n); }
uint8_t host_tick(void) { return lnoc_io_tick(); }
#endif

void USART_UDRE_vect(void);
uint8_t host_uart_write(const uint8_t *data, size_t n) { return uart_write(data, n); }
uint8_t host_uart_free(void) { return uart_free(); }
/* Runs the transmit interrupt while it is enabled, as the UART would: the bytes it sends. */
size_t host_uart_drain(uint8_t *out, size_t max)
{
    size_t n = 0;
    while ((UCSR0B & _BV(UDRIE0)) && n < max) {
        USART_UDRE_vect();
        if (UCSR0B & _BV(UDRIE0)) out[n++] = UDR0;
    }
    return n;
}
