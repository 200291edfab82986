/* The sensor board of Methods 2.1 / S1.4: an Arduino Mega 2560 (ATmega2560, 16 MHz), 20 FSR dividers
 * and a BNO055. The channel plan is the paper's (S1.4: four 4-channel ADS1015 ADCs plus four analog pins);
 * docs/hardware.md "Sensor board wiring" lists the same plan pin by pin. */
#ifndef BOARD_H
#define BOARD_H

#include <stdint.h>

#define FW_VERSION "1.0"
#define N_FSR 20
#define UART_BAUD 115200UL     /* sensors.baud */
#define DEFAULT_RATE_HZ 23     /* sensors.rate, Methods 2.1 */
#define MIN_RATE_HZ 1
#define MAX_RATE_HZ 50         /* a full line is <= 215 bytes = 18.7 ms at 115200 8N1 */
#define TWI_HZ 400000UL        /* ADS1015 and BNO055 both allow fast mode */

/* FSR 1..16: ADS1015 chips on I2C, four single-ended inputs each (AIN0..AIN3 -> FSR 4c+1..4c+4).
 * ADDR pin: U1 GND -> 0x48, U2 VDD -> 0x49, U3 SDA -> 0x4A, U4 SCL -> 0x4B (ADS1015 datasheet, table 4). */
#define N_ADS 4
#define ADS_FIRST_ADDR 0x48
/* PGA +-4.096 V (the dividers reach at most V_ref = 3.3 V): 12-bit two's complement, 2 mV per LSB. */
#define ADS_UV_PER_LSB 2000UL
#define ADS_MAX_CODE 2047

/* FSR 17..20: the Mega's A0..A3 (PF0..PF3), 10-bit, reference AREF wired to the 3.3 V pin that also
 * feeds the dividers (ratiometric: V = code * V_ref / 1024). */
#define MEGA_FIRST_FSR 17
#define MEGA_N 4
#define AREF_MV 3300UL

/* BNO055 (Adafruit breakout, ADR low). */
#define BNO_ADDR 0x28

#endif
