/* Rings of 256 (receive: a whole encoded frame while the bus is polled) and 128 bytes. */
#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#if defined(USART0_RX_vect)
#define RX_VECTOR USART0_RX_vect
#define UDRE_VECTOR USART0_UDRE_vect
#else
#define RX_VECTOR USART_RX_vect
#define UDRE_VECTOR USART_UDRE_vect
#endif

#define TX_SIZE 128u

static volatile uint8_t rx_ring[256];
static volatile uint8_t rx_head;
static volatile uint8_t rx_tail;
static volatile uint8_t tx_ring[TX_SIZE];
static volatile uint8_t tx_head;
static volatile uint8_t tx_tail;

ISR(RX_VECTOR)
{
	uint8_t byte = UDR0;
	uint8_t next = (uint8_t)(rx_head + 1u);
	/* A full ring drops the byte; the frame it belonged to fails its CRC and is counted. */
	if (next != rx_tail) {
		rx_ring[rx_head] = byte;
		rx_head = next;
	}
}

ISR(UDRE_VECTOR)
{
	if (tx_head == tx_tail) {
		UCSR0B &= (uint8_t)~_BV(UDRIE0);
		return;
	}
	UDR0 = tx_ring[tx_tail];
	tx_tail = (uint8_t)((tx_tail + 1u) % TX_SIZE);
}

void uart_init(uint32_t baud)
{
	/* Double speed: 115200 is 2.1 % off and 1,000,000 exact on 16 MHz (UBRR 16 and 1). */
	uint16_t ubrr = (uint16_t)((F_CPU / 4u / baud - 1u) / 2u);
	UBRR0H = (uint8_t)(ubrr >> 8);
	UCSR0A = _BV(U2X0);
	UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
	UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
	/* Last: simavr recomputes its bit time only when UBRR0L is written. */
	UBRR0L = (uint8_t)ubrr;
}

uint8_t uart_pending(void) { return rx_head != rx_tail; }

int16_t uart_read(void)
{
	if (rx_head == rx_tail)
		return -1;
	uint8_t byte = rx_ring[rx_tail];
	rx_tail = (uint8_t)(rx_tail + 1u);
	return byte;
}

void uart_write(uint8_t byte)
{
	uint8_t next = (uint8_t)((tx_head + 1u) % TX_SIZE);
	while (next == tx_tail)
		wdt_reset();
	tx_ring[tx_head] = byte;
	tx_head = next;
	UCSR0B |= _BV(UDRIE0);
}

void uart_sink(uint8_t byte, void *context)
{
	(void)context;
	uart_write(byte);
}

void uart_flush(void)
{
	while (tx_head != tx_tail)
		wdt_reset();
	while (!(UCSR0A & _BV(UDRE0)))
		;
}
