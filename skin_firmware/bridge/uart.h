/* USART0 with interrupt-driven receive and transmit rings. */
#ifndef SKIN_UART_H
#define SKIN_UART_H

#include <stdint.h>

void uart_init(uint32_t baud);
/* Whether a received byte is waiting (call with interrupts off to sleep on it safely). */
uint8_t uart_pending(void);
/* The next received byte, or -1 when none is waiting. */
int16_t uart_read(void);
/* Queue a byte; waits while the transmit ring is full (its interrupt drains it). */
void uart_write(uint8_t byte);
/* A cobs_sink_t for frame_send. */
void uart_sink(uint8_t byte, void *context);
/* Wait until every queued byte has left the shift register. */
void uart_flush(void);

#endif
