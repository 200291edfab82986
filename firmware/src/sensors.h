/* The sensors behind the line: FSR dividers on four ADS1015 and four Mega pins, the BNO055's quaternion. */
#ifndef SENSORS_H
#define SENSORS_H

#include <stdint.h>

/* status word of a sample line (docs/serial-protocol.md "Status field") */
#define ST_IMU_ABSENT 0x001    /* no BNO055 chip id since boot */
#define ST_IMU_LOST 0x002      /* it answered before and does not now (or left fusion mode) */
#define ST_IMU_NODATA 0x004    /* no orientation in this line, not a fault yet: power-on window, fusion
                                  starting, or fewer than 3 missed reads in a row */
#define ST_IMU_MASK 0x007
#define ST_ADS_ABSENT(c) (0x010 << (c)) /* ADS1015 U(c+1) did not answer: FSR 4c+1..4c+4 read 0 */
#define ST_CALIBRATING 0x100   /* one FSR oversampled for `snake calibrate fsr` */

void sensors_init(void);
/* Divider voltages in 0.1 mV units; FSR `cal_fsr` (1..20, 0 none) is averaged over 16 conversions. */
uint16_t fsr_sample(uint16_t out[20], uint8_t cal_fsr);
/* One step of the IMU state machine (a bounded number of I2C transfers); quaternion in 1/16384 units. */
uint16_t imu_step(int16_t q[4], uint32_t now_ms);

#endif
