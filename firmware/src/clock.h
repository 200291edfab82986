/* The board clock (Timer0, 1 kHz) and short sleeps (Timer2). */
#ifndef CLOCK_H
#define CLOCK_H

#include <stdint.h>

extern volatile uint8_t tick8; /* low byte of millis(), readable without disabling interrupts */

void clock_init(void);
uint32_t millis(void);
/* sleep (idle) for at least `us` microseconds, 8..1000 */
void sleep_us(uint16_t us);

#endif
