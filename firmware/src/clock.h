/* The board clock (Timer0, 1 kHz) and short sleeps (Timer2). */
#ifndef CLOCK_H
#define CLOCK_H

#include <stdint.h>

extern volatile uint8_t tick8; /* low byte of millis(), readable without disabling interrupts */

void clock_init(void);
uint32_t millis(void);
/* sleep (idle) until *flag is set by an interrupt or timeout_ms of the 1 kHz tick pass; 0 when the flag came */
int8_t sleep_until(volatile uint8_t *flag, uint8_t timeout_ms);
/* sleep (idle) for at least `us` microseconds */
void sleep_us(uint16_t us);

#endif
