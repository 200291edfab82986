/* I2C master on the ATmega2560's TWI (SCL pin 21 = PD0, SDA pin 20 = PD1); every wait is bounded. */
#ifndef TWI_H
#define TWI_H

#include <stdint.h>

void twi_init(void);
/* Each returns 0 on success, -1 when the slave did not acknowledge or the bus timed out. */
int8_t twi_write(uint8_t addr, const uint8_t *data, uint8_t n);
int8_t twi_read_reg(uint8_t addr, uint8_t reg, uint8_t *data, uint8_t n);

#endif
