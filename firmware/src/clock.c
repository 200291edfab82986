/* Timer0 CTC at 16 MHz / 64 / 250 = 1 kHz exactly: the board time of every line. Timer2 free running at
 * 16 MHz / 64 = 4 us a tick wakes short sleeps, so waits cost no instructions (and no simavr time). */
#include "clock.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <util/atomic.h>

static volatile uint32_t ms_ticks;
volatile uint8_t tick8;
static volatile uint8_t woke;

ISR(TIMER0_COMPA_vect)
{
    ms_ticks++;
    tick8++;
}

ISR(TIMER2_COMPA_vect)
{
    woke = 1;
}

void clock_init(void)
{
    TCCR0A = _BV(WGM01);
    OCR0A = 249;
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(OCIE0A);
    TCCR2A = 0;
    TCCR2B = _BV(CS22); /* Timer2's /64 */
}

uint32_t millis(void)
{
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = ms_ticks; }
    return t;
}

int8_t sleep_until(volatile uint8_t *flag, uint8_t timeout_ms)
{
    uint8_t t0 = tick8;
    for (;;) {
        cli();
        if (*flag) {
            sei();
            return 0;
        }
        if ((uint8_t)(tick8 - t0) > timeout_ms) {
            sei();
            return -1;
        }
        sleep_enable();
        sei();
        sleep_cpu(); /* any interrupt wakes us: the flag's, the tick, a UART byte */
        sleep_disable();
    }
}

void sleep_us(uint16_t us)
{
    while (us) {
        uint16_t step = us > 1000 ? 1000 : us;
        us = (uint16_t)(us - step);
        uint8_t ticks = (uint8_t)((step + 3) / 4);
        if (ticks < 2)
            ticks = 2;
        woke = 0;
        OCR2A = (uint8_t)(TCNT2 + ticks);
        TIFR2 = _BV(OCF2A);
        TIMSK2 = _BV(OCIE2A);
        sleep_until(&woke, 2);
        TIMSK2 = 0;
    }
}
