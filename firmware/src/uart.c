/* USART0 with ring buffers: the sampling loop never waits for the wire. */
#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board.h"

#define TX_SIZE 512U /* two full lines */
#define RX_SIZE 64U

static volatile char tx_buf[TX_SIZE];
static volatile uint16_t tx_head, tx_tail;
static volatile char rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;

void uart_init(void)
{
    /* U2X: 16 MHz / (8 * (16 + 1)) = 117647 baud, 2.1 % off 115200 as on every 16 MHz Arduino */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)((F_CPU / (8UL * UART_BAUD)) - 1);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint16_t uart_tx_free(void)
{
    uint16_t used;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { used = (uint16_t)((tx_head - tx_tail) & (TX_SIZE - 1)); }
    return (uint16_t)(TX_SIZE - 1 - used);
}

uint8_t uart_send(const char *data, uint16_t n)
{
    if (uart_tx_free() < n)
        return 0;
    uint16_t h = tx_head;
    for (uint16_t i = 0; i < n; i++) {
        tx_buf[h] = data[i];
        h = (h + 1) & (TX_SIZE - 1);
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { tx_head = h; }
    UCSR0B |= _BV(UDRIE0);
    return 1;
}

int16_t uart_getc(void)
{
    if (rx_head == rx_tail)
        return -1;
    char c = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1) & (RX_SIZE - 1));
    return (uint8_t)c;
}

ISR(USART0_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (tx_tail + 1) & (TX_SIZE - 1);
}

ISR(USART0_RX_vect)
{
    char c = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1) & (RX_SIZE - 1));
    if (next != rx_tail) { /* a full buffer drops the byte: the command's checksum then fails */
        rx_buf[rx_head] = c;
        rx_head = next;
    }
}
