/* I2C master: START, SLA, bytes, STOP with a bounded wait on TWINT, so a dead or missing chip never hangs
 * the 23 Hz schedule. */
#include "twi.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/twi.h>

#include "board.h"
#include "clock.h"

static volatile uint8_t twi_done;

/* TWINT is only ever waited for through the TWI interrupt: simavr 1.6 marks TWINT "sticky", so a polled
 * TWINT reads 1 again right after the write that should clear it. The ISR masks itself (TWIE off,
 * TWINT written 0 so nothing restarts); the wait sleeps until it or the 1 kHz tick. */
ISR(TWI_vect)
{
    twi_done = 1;
    TWCR = (uint8_t)(TWCR & ~(_BV(TWIE) | _BV(TWINT)));
}

/* 2..3 ms: a byte at 400 kHz takes 22.5 us, so only a held bus or a dead chip gets here. */
#define TWI_TIMEOUT_MS 3U

static int8_t go(uint8_t bits)
{
    twi_done = 0;
    TWCR = (uint8_t)(_BV(TWINT) | _BV(TWEN) | _BV(TWIE) | bits);
    if (sleep_until(&twi_done, TWI_TIMEOUT_MS) == 0)
        return 0;
    /* a held bus: reset the unit so the next transfer starts clean */
    TWCR = 0;
    TWCR = _BV(TWEN);
    return -1;
}

static void stop(void)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    for (uint8_t i = 0; (TWCR & _BV(TWSTO)) && i < 200; i++) {
    }
}

static int8_t start(uint8_t sla)
{
    if (go(_BV(TWSTA)))
        return -1;
    uint8_t st = TW_STATUS;
    if (st != TW_START && st != TW_REP_START)
        return -1;
    TWDR = sla;
    if (go(0))
        return -1;
    st = TW_STATUS;
    /* SLA+W is acknowledged with 0x18; simavr 1.6 reports 0x28 (data ACK) for it: accept both */
    if (sla & 1)
        return st == TW_MR_SLA_ACK ? 0 : -1;
    return (st == TW_MT_SLA_ACK || st == TW_MT_DATA_ACK) ? 0 : -1;
}

static int8_t send(uint8_t b)
{
    TWDR = b;
    if (go(0))
        return -1;
    return TW_STATUS == TW_MT_DATA_ACK ? 0 : -1;
}

void twi_init(void)
{
    TWSR = 0; /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / TWI_HZ - 16) / 2);
    TWCR = _BV(TWEN);
}

int8_t twi_write(uint8_t addr, const uint8_t *data, uint8_t n)
{
    int8_t rc = start((uint8_t)(addr << 1));
    for (uint8_t i = 0; rc == 0 && i < n; i++)
        rc = send(data[i]);
    stop();
    return rc;
}

int8_t twi_read_reg(uint8_t addr, uint8_t reg, uint8_t *data, uint8_t n)
{
    int8_t rc = start((uint8_t)(addr << 1));
    if (rc == 0)
        rc = send(reg);
    if (rc == 0)
        rc = start((uint8_t)((addr << 1) | 1));
    for (uint8_t i = 0; rc == 0 && i < n; i++) {
        uint8_t last = (uint8_t)(i + 1 == n);
        if (go(last ? 0 : _BV(TWEA))) {
            rc = -1;
            break;
        }
        if (TW_STATUS != (last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK)) {
            rc = -1;
            break;
        }
        data[i] = TWDR;
    }
    stop();
    return rc;
}
