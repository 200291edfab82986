/* USART0 (the Mega's USB serial, pins 0/1) at 115200 8N1, interrupt driven in both directions. */
#ifndef UART_H
#define UART_H

#include <stdint.h>

void uart_init(void);
/* Queue n bytes whole, or nothing (returns 0) when the transmit buffer lacks room. */
uint8_t uart_send(const char *data, uint16_t n);
uint16_t uart_tx_free(void);
/* Next received byte, or -1. */
int16_t uart_getc(void);

#endif
