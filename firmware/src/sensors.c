/* ADS1015 single-shot conversions, the Mega's ADC on A0..A3, and the BNO055 state machine. */
#include "sensors.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "clock.h"
#include "twi.h"

#define CAL_SAMPLES 16
/* ADS1015 config (datasheet 8.6.3): OS=1 start, MUX=1xx AINx vs GND, PGA=001 +-4.096 V,
 * MODE=1 single shot, DR=110 3300 SPS, comparator off (00011). */
#define ADS_CONFIG(ch) (0x8000U | ((4U + (ch)) << 12) | 0x0200U | 0x0100U | 0x00C0U | 0x0003U)
/* 1/3300 s, +10 % data-rate tolerance, +25 us wake-up (ADS1015 datasheet 7.5, 8.4.2.1) */
#define ADS_CONVERSION_US 360
#define ADS_POLLS 40 /* config reads while waiting for OS=1; a conversion is ~0.33 ms, a poll ~0.1 ms */

/* BNO055 registers (datasheet 4.2, page 0) */
#define BNO_CHIP_ID 0x00
#define BNO_CHIP_ID_VALUE 0xA0
#define BNO_QUA_W_LSB 0x20
#define BNO_OPR_MODE 0x3D
#define BNO_PWR_MODE 0x3E
#define BNO_SYS_TRIGGER 0x3F
#define BNO_PAGE_ID 0x07
#define BNO_MODE_CONFIG 0x00
#define BNO_MODE_NDOF 0x0C
#define BNO_BOOT_MS 1000U   /* power-on reset to chip id readable: 650 ms typical (datasheet 1.2) */
#define BNO_RETRY_MS 1000U  /* a missing IMU is probed once a second, never waited for */
#define BNO_FAILS_LOST 3    /* consecutive failed reads before the IMU counts as lost (130 ms at 23 Hz) */
#define BNO_MODE_CHECK 23   /* samples between OPR_MODE checks: a chip that reset is back in CONFIG */

static uint8_t ads_ok[N_ADS];

void sensors_init(void)
{
    /* ADC: external AREF (the 3.3 V rail), prescaler 128 -> 125 kHz ADC clock, 104 us a conversion */
    ADMUX = 0;
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    ADCSRB = 0;
    DIDR0 = 0x0F; /* A0..A3 are analog only */
    for (uint8_t c = 0; c < N_ADS; c++)
        ads_ok[c] = 1;
}

static volatile uint8_t adc_done;

ISR(ADC_vect)
{
    adc_done = 1;
}

/* one conversion (13 ADC clocks = 104 us), asleep while it runs */
static uint16_t mega_read(uint8_t pin)
{
    ADMUX = (uint8_t)(pin & 0x07); /* REFS = 00: AREF pin */
    adc_done = 0;
    ADCSRA |= _BV(ADSC) | _BV(ADIE);
    sleep_until(&adc_done, 2);
    ADCSRA &= (uint8_t)~_BV(ADIE);
    return ADC;
}

static int8_t ads_start(uint8_t chip, uint8_t ch)
{
    uint16_t cfg = ADS_CONFIG(ch);
    uint8_t msg[3] = {0x01, (uint8_t)(cfg >> 8), (uint8_t)cfg};
    return twi_write((uint8_t)(ADS_FIRST_ADDR + chip), msg, 3);
}

static int8_t ads_wait(uint8_t chip)
{
    uint8_t cfg[2];
    for (uint8_t i = 0; i < ADS_POLLS; i++) {
        if (twi_read_reg((uint8_t)(ADS_FIRST_ADDR + chip), 0x01, cfg, 2))
            return -1;
        if (cfg[0] & 0x80)
            return 0;
    }
    return -1;
}

static int16_t ads_result(uint8_t chip)
{
    uint8_t r[2];
    if (twi_read_reg((uint8_t)(ADS_FIRST_ADDR + chip), 0x00, r, 2))
        return -1;
    int16_t code = (int16_t)(((uint16_t)r[0] << 8) | r[1]) >> 4;
    return code < 0 ? 0 : code; /* a single-ended input a hair below ground */
}

/* One conversion of input `ch` on every chip at once: the four chips convert in parallel. */
static void ads_round(uint8_t ch, uint32_t sum[N_ADS], uint8_t ok[N_ADS])
{
    for (uint8_t c = 0; c < N_ADS; c++)
        ok[c] = ok[c] && ads_start(c, ch) == 0;
    sleep_us(ADS_CONVERSION_US); /* then the first OS poll normally finds every chip done */
    for (uint8_t c = 0; c < N_ADS; c++) {
        int16_t code = -1;
        if (ok[c] && ads_wait(c) == 0)
            code = ads_result(c);
        if (code < 0)
            ok[c] = 0;
        else
            sum[c] += (uint16_t)code;
    }
}

/* n is 1 or CAL_SAMPLES (16): shifts, not divisions (~600 cycles each on the AVR) */
static uint8_t log2_n(uint8_t n)
{
    return n == CAL_SAMPLES ? 4 : 0;
}

static uint16_t ads_to_tenth_mv(uint32_t code_sum, uint8_t n)
{
    uint8_t sh = log2_n(n);
    return (uint16_t)((code_sum * (ADS_UV_PER_LSB / 100U) + ((1U << sh) >> 1)) >> sh);
}

/* V = code * V_ref / 1024 (ATmega2560 datasheet 26.7) */
static uint16_t mega_to_tenth_mv(uint32_t code_sum, uint8_t n)
{
    uint8_t sh = (uint8_t)(10 + log2_n(n));
    return (uint16_t)((code_sum * (AREF_MV * 10U) + (1UL << (sh - 1))) >> sh);
}

uint16_t fsr_sample(uint16_t out[20], uint8_t cal_fsr)
{
    uint8_t ok[N_ADS];
    uint16_t status = 0;
    for (uint8_t c = 0; c < N_ADS; c++)
        ok[c] = 1;
    for (uint8_t ch = 0; ch < 4; ch++) {
        uint32_t sum[N_ADS] = {0, 0, 0, 0};
        uint8_t n = 1;
        uint8_t cal_chip = 0xFF;
        if (cal_fsr >= 1 && cal_fsr <= 16 && (uint8_t)((cal_fsr - 1) % 4) == ch) {
            n = CAL_SAMPLES;
            cal_chip = (uint8_t)((cal_fsr - 1) / 4);
        }
        ads_round(ch, sum, ok);
        for (uint8_t k = 1; k < n && ok[cal_chip]; k++) {
            uint8_t one[N_ADS] = {0, 0, 0, 0};
            uint32_t s[N_ADS] = {0, 0, 0, 0};
            one[cal_chip] = 1;
            ads_round(ch, s, one);
            ok[cal_chip] = one[cal_chip];
            sum[cal_chip] += s[cal_chip];
        }
        for (uint8_t c = 0; c < N_ADS; c++)
            out[c * 4 + ch] = ok[c] ? ads_to_tenth_mv(sum[c], c == cal_chip ? n : 1) : 0;
    }
    for (uint8_t c = 0; c < N_ADS; c++) {
        ads_ok[c] = ok[c];
        if (!ok[c])
            status |= ST_ADS_ABSENT(c);
    }
    for (uint8_t p = 0; p < MEGA_N; p++) {
        uint8_t fsr = (uint8_t)(MEGA_FIRST_FSR + p);
        uint8_t n = fsr == cal_fsr ? CAL_SAMPLES : 1;
        uint32_t sum = 0;
        for (uint8_t k = 0; k < n; k++)
            sum += mega_read(p);
        out[fsr - 1] = mega_to_tenth_mv(sum, n);
    }
    if (cal_fsr)
        status |= ST_CALIBRATING;
    return status;
}

/* ---- BNO055 ---- */

enum imu_state { IMU_PROBE, IMU_CONFIG, IMU_RUN, IMU_DOWN };
static uint8_t imu_state = IMU_PROBE;
static uint8_t imu_seen; /* answered with its chip id at least once since boot */
static uint8_t imu_fails;
static uint8_t imu_checks;
static uint8_t imu_fresh; /* samples of all-zero fusion output in a row */
static uint32_t imu_next_probe;

static int8_t bno_write(uint8_t reg, uint8_t value)
{
    uint8_t msg[2] = {reg, value};
    return twi_write(BNO_ADDR, msg, 2);
}

/* Chip id, then CONFIG mode: the switch from a fusion mode takes 19 ms (datasheet table 3-6), so the
 * rest of the set-up waits for the next sample. */
static int8_t bno_enter_config(void)
{
    uint8_t id = 0;
    if (twi_read_reg(BNO_ADDR, BNO_CHIP_ID, &id, 1) || id != BNO_CHIP_ID_VALUE)
        return -1;
    return bno_write(BNO_OPR_MODE, BNO_MODE_CONFIG);
}

/* Page 0, normal power, internal oscillator, then NDOF fusion (datasheet 3.3, 4.3.61); 7 ms to switch. */
static int8_t bno_start_fusion(void)
{
    if (bno_write(BNO_PAGE_ID, 0) || bno_write(BNO_PWR_MODE, 0) || bno_write(BNO_SYS_TRIGGER, 0) ||
        bno_write(BNO_OPR_MODE, BNO_MODE_NDOF))
        return -1;
    return 0;
}

uint16_t imu_step(int16_t q[4], uint32_t now_ms)
{
    q[0] = q[1] = q[2] = q[3] = 0;
    if (imu_state == IMU_CONFIG) {
        if (bno_start_fusion()) {
            imu_state = IMU_DOWN;
            imu_next_probe = now_ms + BNO_RETRY_MS;
            return ST_IMU_LOST;
        }
        imu_state = IMU_RUN;
        imu_fails = 0;
        imu_checks = 0;
        imu_fresh = 0;
        return ST_IMU_NODATA; /* NDOF needs 7 ms after the switch: read it next sample */
    }
    if (imu_state != IMU_RUN) {
        if ((int32_t)(now_ms - imu_next_probe) < 0)
            goto down;
        imu_next_probe = now_ms + (imu_state == IMU_PROBE && now_ms < BNO_BOOT_MS ? 0 : BNO_RETRY_MS);
        if (bno_enter_config())
            goto down;
        imu_seen = 1;
        imu_state = IMU_CONFIG;
        return ST_IMU_NODATA;
    }
    if (++imu_checks >= BNO_MODE_CHECK) {
        uint8_t mode = 0;
        imu_checks = 0;
        if (twi_read_reg(BNO_ADDR, BNO_OPR_MODE, &mode, 1) == 0 && (mode & 0x0F) != BNO_MODE_NDOF) {
            imu_state = IMU_DOWN; /* it reset behind our back: configure again */
            imu_next_probe = now_ms;
            return ST_IMU_LOST;
        }
    }
    uint8_t raw[8];
    if (twi_read_reg(BNO_ADDR, BNO_QUA_W_LSB, raw, 8)) {
        if (++imu_fails >= BNO_FAILS_LOST) {
            imu_state = IMU_DOWN;
            imu_next_probe = now_ms + BNO_RETRY_MS;
            return ST_IMU_LOST;
        }
        return ST_IMU_NODATA; /* one missed read is no fault yet */
    }
    imu_fails = 0;
    uint8_t any = 0;
    for (uint8_t i = 0; i < 4; i++) {
        q[i] = (int16_t)((uint16_t)raw[2 * i] | ((uint16_t)raw[2 * i + 1] << 8));
        any |= q[i] != 0;
    }
    if (!any) { /* fusion not running (yet): all-zero output */
        if (++imu_fresh > BNO_MODE_CHECK) {
            imu_state = IMU_DOWN;
            imu_next_probe = now_ms;
            return ST_IMU_LOST;
        }
        return ST_IMU_NODATA;
    }
    imu_fresh = 0;
    return 0;
down:
    if (!imu_seen)
        return now_ms < BNO_BOOT_MS ? ST_IMU_NODATA : ST_IMU_ABSENT;
    return ST_IMU_LOST;
}
