/* The sensor board's firmware: 20 FSR voltages and the BNO055 quaternion on a fixed 23 Hz schedule, one
 * checksummed line per sample (docs/serial-protocol.md), commands RATE, CAL and INFO from the host. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <string.h>
#include <util/atomic.h>

#include "board.h"
#include "clock.h"
#include "sensors.h"
#include "twi.h"
#include "uart.h"

static void timers_init(void)
{
    clock_init();
    /* Timer1 free running at 16 MHz / 64 = 4 us a tick: measures the sample's work */
    TCCR1A = 0;
    TCCR1B = _BV(CS11) | _BV(CS10);
}

/* ---- line formatting ---- */

static char line[240];
static uint8_t len;

static void put_c(char c)
{
    line[len++] = c;
}

static void put_s(const char *s)
{
    while (*s)
        put_c(*s++);
}

/* Decimal digits by subtracting powers of ten: a 32-bit division costs ~600 cycles on the AVR, and a line
 * has 26 numbers (with divisions the formatting alone took 11 ms of the 43 ms period). */
static const uint32_t pow10[] PROGMEM = {1000000000UL, 100000000UL, 10000000UL, 1000000UL, 100000UL,
                                         10000UL,      1000UL,      100UL,      10UL,      1UL};

/* v with at least min_digits digits (leading zeros), and a '.' before the last `decimals` of them */
static void put_dec(uint32_t v, uint8_t min_digits, uint8_t decimals)
{
    uint8_t i = 0;
    while (i < 9 && (uint8_t)(10 - i) > min_digits && v < pgm_read_dword(&pow10[i]))
        i++; /* leading zeros nobody asked for */
    for (; i < 10; i++) {
        uint32_t p = pgm_read_dword(&pow10[i]);
        char d = '0';
        while (v >= p) {
            v -= p;
            d++;
        }
        if (decimals && (uint8_t)(10 - i) == decimals)
            put_c('.');
        put_c(d);
    }
}

static void put_u32(uint32_t v)
{
    put_dec(v, 1, 0);
}

static void put_hex(uint16_t v)
{
    static const char hex[] PROGMEM = "0123456789ABCDEF";
    uint8_t started = 0;
    for (int8_t shift = 12; shift >= 0; shift -= 4) {
        uint8_t nib = (uint8_t)((v >> shift) & 0x0F);
        if (nib || started || shift == 0) {
            put_c((char)pgm_read_byte(&hex[nib]));
            started = 1;
        }
    }
}

/* value in units of 10^-decimals, with a sign */
static void put_fixed(int32_t v, uint8_t decimals)
{
    if (v < 0) {
        put_c('-');
        v = -v;
    }
    put_dec((uint32_t)v, (uint8_t)(decimals + 1), decimals);
}

/* '*', the XOR of every byte after '$', CR LF (NMEA 0183 style) */
static void finish_line(void)
{
    static const char hex[] PROGMEM = "0123456789ABCDEF";
    uint8_t x = 0;
    for (uint8_t i = 1; i < len; i++)
        x ^= (uint8_t)line[i];
    put_c('*');
    put_c((char)pgm_read_byte(&hex[x >> 4]));
    put_c((char)pgm_read_byte(&hex[x & 0x0F]));
    put_c('\r');
    put_c('\n');
}

/* ---- state ---- */

static uint8_t rate_hz = DEFAULT_RATE_HZ;
static uint8_t cal_fsr;
static uint32_t sequence;
static uint32_t tx_drops;
static uint16_t loop_ticks, loop_max_ticks;

static void send_line(void)
{
    finish_line();
    if (!uart_send(line, len))
        tx_drops++;
}

/* at boot the banner starts "$INF,boot,": the host then knows its earlier commands were lost */
static void send_info(uint8_t boot)
{
    len = 0;
    put_s(boot ? "$INF,boot,fw=" FW_VERSION ",rate=" : "$INF,fw=" FW_VERSION ",rate=");
    put_u32(rate_hz);
    put_s(",cal=");
    put_u32(cal_fsr);
    put_s(",loop_us=");
    put_u32(4UL * loop_ticks);
    put_s(",loop_max_us=");
    put_u32(4UL * loop_max_ticks);
    put_s(",tx_drops=");
    put_u32(tx_drops);
    send_line();
}

static void sample(uint32_t board_ms)
{
    uint16_t start = TCNT1;
    uint16_t v[N_FSR];
    int16_t q[4];
    uint16_t status = fsr_sample(v, cal_fsr);
    status |= imu_step(q, board_ms);
    len = 0;
    put_s("$SNK,");
    put_u32(sequence++);
    put_c(',');
    put_u32(board_ms);
    for (uint8_t i = 0; i < N_FSR; i++) {
        put_c(',');
        put_dec(v[i], 5, 4); /* 0.1 mV units -> V with 4 decimals */
    }
    for (uint8_t i = 0; i < 4; i++) {
        /* 1 unit = 1/16384 (BNO055 datasheet 3.6.5.5) -> 5 decimals, rounded half away from zero */
        uint32_t mag = (uint32_t)(q[i] < 0 ? -(int32_t)q[i] : q[i]);
        int32_t scaled = (int32_t)((mag * 100000UL + 8192UL) >> 14);
        put_c(',');
        put_fixed(q[i] < 0 ? -scaled : scaled, 5);
    }
    put_c(',');
    put_hex(status);
    send_line();
    loop_ticks = (uint16_t)(TCNT1 - start);
    if (loop_ticks > loop_max_ticks)
        loop_max_ticks = loop_ticks;
}

/* ---- commands: $RATE,<hz> / $CAL,<fsr> / $INFO, each with an optional *CC ---- */

static char cmd[40];
static uint8_t cmd_len;

static void reply_error(const char *why)
{
    len = 0;
    put_s("$ERR,");
    put_s(why);
    send_line();
}

static uint8_t hex_val(char c)
{
    if (c >= '0' && c <= '9')
        return (uint8_t)(c - '0');
    if (c >= 'A' && c <= 'F')
        return (uint8_t)(c - 'A' + 10);
    if (c >= 'a' && c <= 'f')
        return (uint8_t)(c - 'a' + 10);
    return 0xFF;
}

static int16_t parse_number(const char *s)
{
    int16_t v = 0;
    if (!*s)
        return -1;
    for (; *s; s++) {
        if (*s < '0' || *s > '9' || v > 1000)
            return -1;
        v = (int16_t)(v * 10 + (*s - '0'));
    }
    return v;
}

/* returns nonzero when the rate changed (the schedule restarts) */
static uint8_t handle_command(void)
{
    if (cmd_len == 0 || cmd[0] != '$') {
        reply_error("command must start with $");
        return 0;
    }
    char *star = strchr(cmd, '*');
    if (star) {
        uint8_t hi = hex_val(star[1]), lo = star[1] ? hex_val(star[2]) : 0xFF;
        uint8_t x = 0;
        for (char *p = cmd + 1; p < star; p++)
            x ^= (uint8_t)*p;
        if (hi == 0xFF || lo == 0xFF || star[3] != 0 || (uint8_t)((hi << 4) | lo) != x) {
            reply_error("checksum");
            return 0;
        }
        *star = 0;
    }
    char *body = cmd + 1;
    if (strcmp(body, "INFO") == 0) {
        send_info(0);
        return 0;
    }
    /* NAME,<number> commands: the value's range, where it goes, and whether the schedule restarts */
    static const struct {
        const char *name;
        int16_t lo, hi;
        uint8_t *target;
        uint8_t restart;
        const char *range;
    } setters[] = {
        {"RATE,", MIN_RATE_HZ, MAX_RATE_HZ, &rate_hz, 1, "RATE wants 1..50 Hz"},
        {"CAL,", 0, N_FSR, &cal_fsr, 0, "CAL wants FSR 1..20, or 0 to end"},
    };
    for (uint8_t i = 0; i < sizeof setters / sizeof setters[0]; i++) {
        uint8_t n = (uint8_t)strlen(setters[i].name);
        if (strncmp(body, setters[i].name, n) != 0)
            continue;
        int16_t v = parse_number(body + n);
        if (v < setters[i].lo || v > setters[i].hi) {
            reply_error(setters[i].range);
            return 0;
        }
        *setters[i].target = (uint8_t)v;
        len = 0;
        put_s("$ACK,");
        put_s(setters[i].name);
        put_u32((uint32_t)v);
        send_line();
        return setters[i].restart;
    }
    reply_error("unknown command");
    return 0;
}

static uint8_t poll_commands(void)
{
    uint8_t restart = 0;
    int16_t c;
    while ((c = uart_getc()) >= 0) {
        if (c == '\n' || c == '\r') {
            if (cmd_len) {
                cmd[cmd_len] = 0;
                restart |= handle_command();
            }
            cmd_len = 0;
        } else if (cmd_len < sizeof cmd - 1) {
            cmd[cmd_len++] = (char)c;
        } else {
            cmd_len = 0; /* an overlong command is dropped whole */
            reply_error("command too long");
        }
    }
    return restart;
}

int main(void)
{
    timers_init();
    uart_init();
    twi_init();
    sensors_init();
    set_sleep_mode(SLEEP_MODE_IDLE);
    sei();
    send_info(1);

    /* fixed schedule: sample k of each second is due at base + k * 1000 / rate ms, so the mean rate is
     * exact and no sample drifts by more than 1 ms */
    uint32_t base = millis();
    uint8_t k = 0;
    uint32_t due = base; /* computed once a slot: a 32-bit division costs ~600 cycles */
    for (;;) {
        if (poll_commands()) {
            base = millis() + 1;
            k = 0;
            due = base;
        }
        if ((int32_t)(millis() - due) >= 0) {
            sample(due);
            /* a sample that overran its next slot gives the missed slots up (the sequence gap shows them) */
            do {
                if (++k >= rate_hz) {
                    k = 0;
                    base += 1000;
                }
                due = base + (uint32_t)k * 1000U / rate_hz;
                if ((int32_t)(millis() - due) > 0)
                    sequence++;
            } while ((int32_t)(millis() - due) > 0);
            continue;
        }
        cli();
        if ((int32_t)(millis() - due) < 0) {
            sleep_enable();
            sei();
            sleep_cpu(); /* the 1 kHz tick or a received byte wakes us */
            sleep_disable();
        }
        sei();
    }
}
