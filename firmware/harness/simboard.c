/* simboard: the sensor board's firmware ELF on simavr's ATmega2560, with the board around it emulated:
 * 20 FSR divider voltages (four ADS1015 on I2C and the Mega's A0..A3), a BNO055 on I2C (chip id, operating
 * mode, quaternion), and USART0 on a pseudo-terminal that a driver opens like /dev/ttyACM0.
 *
 * simboard --elf FILE --pty PATH [--pre EVENT]... [--events FILE|-] [--speed X] [--log FILE] [--duration S]
 *
 * Events (a file, or "-" for a pipe on stdin), one a line, "<t> <what> <args>" with t in simulated
 * seconds (anything <= now acts at once):
 *   v <fsr 1..20> <volts>          one divider voltage
 *   vall <v1> ... <v20>            all twenty
 *   q <w> <x> <y> <z>              the BNO055's fused orientation
 *   imu on|off|reset               chip present / gone from the bus / back in CONFIG mode (a power glitch)
 *   ads <1..4> on|off              one ADS1015 present / gone
 *   reset                          the MCU resets (a Mega resets when the host opens its port: DTR)
 *   quit                           stop
 * --pre "imu off" applies an event (without its time) before the first instruction.
 * --speed X paces simulated time at X times wall time (0: as fast as the host allows, the default).
 * --log FILE gets one line per UART line: "<simulated us of its '$'> <line>".
 * Byte flow to the pty is never lost: when the reader falls behind, the simulation waits for it.
 * Debugging: SIMBOARD_TRACE_TWI=1 prints every I2C message and status; SIMBOARD_PROFILE=FILE writes a
 * histogram of sampled program counters (byte addresses, for avr-nm). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_twi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_time.h"

#define N_FSR 20
#define N_ADS 4
#define ADS_ADDR 0x48
#define BNO_ADDR 0x28
#define AREF_MV 3300
#define ADS_LSB_V 0.002 /* PGA +-4.096 V, 12 bits */

static avr_t *avr;
static double volts[N_FSR];
static volatile sig_atomic_t stop_requested;

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "simboard: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(2);
}

static double sim_seconds(void)
{
    return (double)avr->cycle / (double)avr->frequency;
}

/* ---------------- FSR voltages on the Mega's ADC (FSR 17..20 on A0..A3) ---------------- */

static avr_irq_t *adc_irq;

static void mega_apply(void)
{
    for (int p = 0; p < 4; p++) {
        double v = volts[16 + p];
        if (v < 0)
            v = 0;
        /* simavr scales mV by 1023 / Vref; the ATmega2560 datasheet (26.7) by 1024 / Vref */
        avr_raise_irq(adc_irq + ADC_IRQ_ADC0 + p, (uint32_t)lround(v * 1000.0 * 1024.0 / 1023.0));
    }
}

/* ---------------- I2C bus: four ADS1015 and a BNO055 ---------------- */

typedef struct {
    int present;
    uint8_t pointer;
    uint16_t config;
    uint16_t conversion;
    int mux;
    avr_cycle_count_t ready_at;
    uint8_t wbuf[2];
    int windex;
    int rindex;
} ads_t;

typedef struct {
    int present;
    avr_cycle_count_t switching_until; /* an operating-mode switch in progress ignores writes */
    uint8_t regs[128];
    uint8_t pointer;
    int windex;
    double q[4];
} bno_t;

static ads_t ads[N_ADS];
static bno_t bno;
static avr_irq_t *twi_irq;
static int selected = -1; /* 0..3 ADS, 4 BNO, -1 none */

static uint16_t ads_config_read(ads_t *a)
{
    uint16_t c = a->config & 0x7FFF;
    if (avr->cycle >= a->ready_at)
        c |= 0x8000; /* OS reads 1 once the conversion is done */
    return c;
}

static void ads_register_write(int chip, ads_t *a)
{
    uint16_t value = (uint16_t)(a->wbuf[0] << 8 | a->wbuf[1]);
    if (a->pointer != 1)
        return; /* thresholds: the firmware does not use them */
    a->config = value;
    if (value & 0x8000) {
        a->mux = (value >> 12) & 7;
        int ch = a->mux >= 4 ? a->mux - 4 : 0; /* single ended AINx; differential is never used */
        double v = volts[chip * 4 + ch];
        long code = lround(floor(v / ADS_LSB_V + 1e-9)); /* 1e-9: 0.7 / 0.002 is 349.99... in binary */
        if (code > 2047)
            code = 2047;
        if (code < 0)
            code = 0;
        a->conversion = (uint16_t)(code << 4);
        /* 3300 SPS: 1/3300 s a conversion plus 25 us wake-up (ADS1015 datasheet 8.4.2.1) */
        a->ready_at = avr->cycle + avr_usec_to_cycles(avr, 303 + 25);
    }
}

static void bno_reset_regs(void)
{
    memset(bno.regs, 0, sizeof bno.regs);
    bno.regs[0x00] = 0xA0; /* CHIP_ID */
    bno.regs[0x01] = 0xFB; /* ACC_ID */
    bno.regs[0x02] = 0x32; /* MAG_ID */
    bno.regs[0x03] = 0x0F; /* GYR_ID */
    bno.regs[0x04] = 0x11; /* SW_REV */
    bno.regs[0x05] = 0x03;
    bno.regs[0x3D] = 0x00; /* OPR_MODE: CONFIG after reset */
    bno.regs[0x39] = 0x00; /* SYS_STATUS: idle */
}

static uint8_t bno_read(uint8_t reg)
{
    uint8_t mode = bno.regs[0x3D] & 0x0F;
    if (reg >= 0x20 && reg <= 0x27) {
        if (mode < 0x08)
            return 0; /* no fusion output outside the fusion modes */
        int i = (reg - 0x20) / 2;
        long raw = lround(bno.q[i] * 16384.0);
        if (raw > 32767)
            raw = 32767;
        if (raw < -32768)
            raw = -32768;
        uint16_t u = (uint16_t)(int16_t)raw;
        return (reg - 0x20) % 2 ? (uint8_t)(u >> 8) : (uint8_t)u;
    }
    if (reg == 0x39)
        return mode >= 0x08 ? 5 : 0; /* 5: fusion algorithm running */
    return reg < sizeof bno.regs ? bno.regs[reg] : 0;
}

static void bno_write(uint8_t reg, uint8_t v)
{
    if (reg >= sizeof bno.regs)
        return;
    if (reg == 0x3F && (v & 0x20)) { /* RST_SYS */
        bno_reset_regs();
        return;
    }
    if (avr->cycle < bno.switching_until)
        return;
    if (reg == 0x3D && (v & 0x0F) != (bno.regs[0x3D] & 0x0F)) {
        /* datasheet table 3-6: any mode -> CONFIG takes 19 ms, CONFIG -> any mode 7 ms */
        int to_config = (v & 0x0F) == 0;
        bno.switching_until = avr->cycle + avr_usec_to_cycles(avr, to_config ? 19000 : 7000);
    }
    if (reg == 0x3D || reg == 0x3E || reg == 0x3F || reg == 0x07 || reg == 0x3B || reg == 0x41 || reg == 0x42)
        bno.regs[reg] = v;
}

static void twi_reply(uint8_t msg, uint8_t addr, uint8_t data)
{
    avr_raise_irq(twi_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(msg, addr, data));
}

static void twi_status_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    fprintf(stderr, "twi status %02x at %llu\n", value, (unsigned long long)avr->cycle);
}

static void twi_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_twi_msg_irq_t v;
    v.u.v = value;
    uint8_t msg = v.u.twi.msg;
    if (getenv("SIMBOARD_TRACE_TWI"))
        fprintf(stderr, "twi %02x addr %02x data %02x\n", msg, v.u.twi.addr, v.u.twi.data);
    if (msg & TWI_COND_STOP)
        selected = -1;
    if (msg & TWI_COND_START) {
        uint8_t a7 = v.u.twi.addr >> 1;
        selected = -1;
        if (a7 >= ADS_ADDR && a7 < ADS_ADDR + N_ADS && ads[a7 - ADS_ADDR].present) {
            selected = a7 - ADS_ADDR;
            ads[selected].windex = 0;
            ads[selected].rindex = 0;
        } else if (a7 == BNO_ADDR && bno.present) {
            selected = 4;
            bno.windex = 0;
        }
        if (selected >= 0)
            twi_reply(TWI_COND_ACK, v.u.twi.addr, 1);
        return; /* an address byte is not a data byte */
    }
    if (selected < 0)
        return;
    if (msg & TWI_COND_WRITE) {
        twi_reply(TWI_COND_ACK, v.u.twi.addr, 1);
        uint8_t b = v.u.twi.data;
        if (selected == 4) {
            if (bno.windex++ == 0)
                bno.pointer = b;
            else
                bno_write(bno.pointer++, b);
        } else {
            ads_t *a = &ads[selected];
            if (a->windex == 0)
                a->pointer = b & 3;
            else if (a->windex <= 2)
                a->wbuf[a->windex - 1] = b;
            if (++a->windex == 3)
                ads_register_write(selected, a);
        }
    }
    if (msg & TWI_COND_READ) {
        uint8_t b;
        if (selected == 4) {
            b = bno_read(bno.pointer++);
        } else {
            ads_t *a = &ads[selected];
            uint16_t r = a->pointer == 0 ? a->conversion : a->pointer == 1 ? ads_config_read(a) : 0;
            b = a->rindex++ % 2 ? (uint8_t)r : (uint8_t)(r >> 8);
        }
        twi_reply(TWI_COND_READ, v.u.twi.addr, b);
    }
}

/* ---------------- UART <-> pty ---------------- */

static int pty_master = -1, pty_slave = -1;
static char *pty_link;
static uint8_t *tx_buf; /* board -> host bytes not yet taken by the pty */
static size_t tx_len, tx_cap;
static uint8_t rx_buf[4096]; /* host -> board bytes not yet fed to the UART */
static size_t rx_len;
static int uart_xon = 1;
static avr_irq_t *uart_irq;
static FILE *log_file;
static char log_line[1024];
static size_t log_len;
static uint64_t line_start_us;
static unsigned long lines_out;

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    if (tx_len == tx_cap) {
        tx_cap = tx_cap ? tx_cap * 2 : 65536;
        tx_buf = realloc(tx_buf, tx_cap);
        if (!tx_buf)
            die("out of memory");
    }
    tx_buf[tx_len++] = b;
    if (b == '$' && log_len == 0)
        line_start_us = avr_cycles_to_usec(avr, avr->cycle);
    if (b == '\n') {
        lines_out++;
        if (log_file) {
            while (log_len && (log_line[log_len - 1] == '\r'))
                log_len--;
            fprintf(log_file, "%llu %.*s\n", (unsigned long long)line_start_us, (int)log_len, log_line);
        }
        log_len = 0;
    } else if (log_len < sizeof log_line - 1) {
        log_line[log_len++] = (char)b;
    }
}

static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    uart_xon = 1;
}

static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    uart_xon = 0;
}

static void pty_open(const char *link)
{
    struct termios t;
    if (openpty(&pty_master, &pty_slave, NULL, NULL, NULL) < 0)
        die("openpty: %s", strerror(errno));
    /* raw from the start: no echo or newline translation before the driver configures the port */
    tcgetattr(pty_slave, &t);
    cfmakeraw(&t);
    tcsetattr(pty_slave, TCSANOW, &t);
    fcntl(pty_master, F_SETFL, O_NONBLOCK);
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp%d", link, (int)getpid());
    unlink(tmp);
    if (symlink(ptsname(pty_master), tmp) < 0 || rename(tmp, link) < 0)
        die("cannot link %s to the pty: %s", link, strerror(errno));
    pty_link = strdup(link);
}

/* returns nonzero while the host lags behind by more than a pty buffer */
static int pty_service(void)
{
    while (tx_len) {
        ssize_t n = write(pty_master, tx_buf, tx_len);
        if (n <= 0)
            break;
        memmove(tx_buf, tx_buf + n, tx_len - (size_t)n);
        tx_len -= (size_t)n;
    }
    if (rx_len < sizeof rx_buf) {
        ssize_t n = read(pty_master, rx_buf + rx_len, sizeof rx_buf - rx_len);
        if (n > 0)
            rx_len += (size_t)n;
    }
    /* host -> board: the UART's receive FIFO takes bytes while it signals XON, as uart_pty does */
    size_t fed = 0;
    while (fed < rx_len && uart_xon && fed < 16)
        avr_raise_irq(uart_irq + UART_IRQ_INPUT, rx_buf[fed++]);
    memmove(rx_buf, rx_buf + fed, rx_len - fed);
    rx_len -= fed;
    return tx_len > 4096;
}

/* ---------------- events ---------------- */

static FILE *events;
static char pending[4096];
static int have_pending;
static double pending_t;

static void apply_event(const char *what, char *args)
{
    if (strcmp(what, "v") == 0) {
        int fsr;
        double v;
        if (sscanf(args, "%d %lf", &fsr, &v) != 2 || fsr < 1 || fsr > N_FSR)
            die("event 'v %s': wants an FSR 1..20 and volts", args);
        volts[fsr - 1] = v;
    } else if (strcmp(what, "vall") == 0) {
        char *p = args;
        for (int i = 0; i < N_FSR; i++) {
            char *end;
            volts[i] = strtod(p, &end);
            if (end == p)
                die("event 'vall': wants 20 voltages");
            p = end;
        }
    } else if (strcmp(what, "q") == 0) {
        if (sscanf(args, "%lf %lf %lf %lf", &bno.q[0], &bno.q[1], &bno.q[2], &bno.q[3]) != 4)
            die("event 'q %s': wants w x y z", args);
    } else if (strcmp(what, "imu") == 0) {
        if (strncmp(args, "on", 2) == 0)
            bno.present = 1;
        else if (strncmp(args, "off", 3) == 0)
            bno.present = 0;
        else if (strncmp(args, "reset", 5) == 0)
            bno_reset_regs();
        else
            die("event 'imu %s': wants on, off or reset", args);
    } else if (strcmp(what, "ads") == 0) {
        int chip;
        char state[8];
        if (sscanf(args, "%d %7s", &chip, state) != 2 || chip < 1 || chip > N_ADS)
            die("event 'ads %s': wants a chip 1..4 and on|off", args);
        ads[chip - 1].present = strcmp(state, "on") == 0;
    } else if (strcmp(what, "reset") == 0) {
        avr_reset(avr);
        avr->frequency = 16000000;
        mega_apply();
    } else if (strcmp(what, "quit") == 0) {
        stop_requested = 1;
    } else {
        die("unknown event '%s'", what);
    }
    mega_apply();
}

/* Reads and applies every event that is due; holds the first one that is not. */
static void events_service(void)
{
    while (events) {
        if (!have_pending) {
            if (!fgets(pending, sizeof pending, events)) {
                if (feof(events)) {
                    if (events != stdin)
                        fclose(events);
                    events = NULL;
                }
                clearerr(stdin);
                return;
            }
            char *hash = strchr(pending, '#');
            if (hash)
                *hash = 0;
            char *end;
            pending_t = strtod(pending, &end);
            if (end == pending)
                continue; /* blank or comment */
            memmove(pending, end, strlen(end) + 1);
            have_pending = 1;
        }
        if (pending_t > sim_seconds())
            return;
        have_pending = 0;
        char what[16] = "";
        int used = 0;
        if (sscanf(pending, " %15s %n", what, &used) < 1)
            continue;
        char *args = pending + used;
        args[strcspn(args, "\r\n")] = 0;
        apply_event(what, args);
    }
}

/* ---------------- time ---------------- */

static double speed;
static struct timespec wall0;

static double wall_seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - wall0.tv_sec) + 1e-9 * (double)(t.tv_nsec - wall0.tv_nsec);
}

/* simavr calls this when the core sleeps; the default would pace at real time */
static void sleep_hook(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long;
    if (speed > 0) {
        double ahead = sim_seconds() / speed - wall_seconds();
        if (ahead > 0.002)
            usleep((useconds_t)(ahead * 1e6));
    }
}

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *pty = NULL, *events_path = NULL, *log_path = NULL;
    double duration = 0;
    const char *pre[32];
    int n_pre = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *val = i + 1 < argc ? argv[i + 1] : NULL;
        if (!val)
            die("%s wants a value (see the comment at the top of simboard.c)", a);
        if (strcmp(a, "--elf") == 0)
            elf = val;
        else if (strcmp(a, "--pty") == 0)
            pty = val;
        else if (strcmp(a, "--events") == 0)
            events_path = val;
        else if (strcmp(a, "--pre") == 0 && n_pre < 32)
            pre[n_pre++] = val;
        else if (strcmp(a, "--log") == 0)
            log_path = val;
        else if (strcmp(a, "--speed") == 0)
            speed = atof(val);
        else if (strcmp(a, "--duration") == 0)
            duration = atof(val);
        else
            die("unknown option %s", a);
        i++;
    }
    if (!elf || !pty)
        die("usage: simboard --elf FILE --pty PATH [--pre EVENT]... [--events FILE|-] [--speed X] [--log FILE] "
            "[--duration S]");
    prctl(PR_SET_PDEATHSIG, SIGTERM); /* a killed test takes its board with it */
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0)
        die("cannot read %s", elf);
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr)
        die("simavr has no atmega2560");
    avr_init(avr);
    avr->frequency = 16000000;
    avr_load_firmware(avr, &fw);
    avr->frequency = 16000000; /* the ELF carries no .mmcu section (it breaks .data on simavr) */
    avr->vcc = 5000;
    avr->avcc = 5000;
    avr->aref = AREF_MV; /* AREF wired to the 3.3 V rail that feeds the dividers */
    avr->sleep = sleep_hook;
    avr->log = LOG_ERROR;

    adc_irq = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, 0);
    twi_irq = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), 0);
    avr_irq_register_notify(twi_irq + TWI_IRQ_OUTPUT, twi_hook, NULL);
    if (getenv("SIMBOARD_TRACE_TWI"))
        avr_irq_register_notify(twi_irq + TWI_IRQ_STATUS, twi_status_hook, NULL);
    uart_irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), 0);
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(uart_irq + UART_IRQ_OUTPUT, uart_out_hook, NULL);
    avr_irq_register_notify(uart_irq + UART_IRQ_OUT_XON, uart_xon_hook, NULL);
    avr_irq_register_notify(uart_irq + UART_IRQ_OUT_XOFF, uart_xoff_hook, NULL);

    for (int c = 0; c < N_ADS; c++) {
        ads[c].present = 1;
        ads[c].config = 0x8583; /* power-on default */
    }
    bno.present = 1;
    bno.q[0] = 1.0;
    bno_reset_regs();
    mega_apply();
    for (int i = 0; i < n_pre; i++) {
        char buf[4096], what[16] = "";
        int used = 0;
        snprintf(buf, sizeof buf, "%s", pre[i]);
        if (sscanf(buf, " %15s %n", what, &used) < 1)
            die("--pre '%s' is not an event", pre[i]);
        apply_event(what, buf + used);
    }

    if (log_path && !(log_file = fopen(log_path, "w")))
        die("cannot write %s: %s", log_path, strerror(errno));
    if (events_path) {
        if (strcmp(events_path, "-") == 0) {
            events = stdin;
            fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);
        } else if (!(events = fopen(events_path, "r"))) {
            die("cannot read %s: %s", events_path, strerror(errno));
        }
    }
    events_service(); /* the t=0 events hold from the first instruction */
    pty_open(pty);
    clock_gettime(CLOCK_MONOTONIC, &wall0);

    unsigned *profile = getenv("SIMBOARD_PROFILE") ? calloc(65536, sizeof(unsigned)) : NULL;
    avr_cycle_count_t last_service = 0;
    unsigned runs = 0;
    unsigned long long instructions = 0;
    int state = cpu_Running;
    while (!stop_requested && state != cpu_Done && state != cpu_Crashed) {
        instructions += avr->state == cpu_Running;
        if (profile && avr->state == cpu_Running && instructions % 97 == 0)
            profile[avr->pc / 2 % 65536]++;
        state = avr_run(avr);
        if (++runs < 16384 && avr->cycle - last_service < 16000) /* service every simulated ms */
            continue;
        runs = 0;
        last_service = avr->cycle;
        events_service();
        while (pty_service() && !stop_requested)
            usleep(500); /* the reader is behind: wait for it rather than lose bytes */
        if (duration > 0 && sim_seconds() >= duration)
            break;
        if (log_file && lines_out % 64 == 0)
            fflush(log_file);
    }
    /* let the host take the last bytes */
    for (int i = 0; i < 200 && tx_len; i++) {
        pty_service();
        usleep(1000);
    }
    double wall = wall_seconds();
    fprintf(stderr, "simboard: %.3f s simulated in %.3f s wall (%.2fx), %lu lines, %llu instructions, state %d\n",
            sim_seconds(), wall, wall > 0 ? sim_seconds() / wall : 0.0, lines_out, instructions, state);
    if (log_file)
        fclose(log_file);
    if (profile) {
        FILE *pf = fopen(getenv("SIMBOARD_PROFILE"), "w");
        for (unsigned i = 0; pf && i < 65536; i++)
            if (profile[i])
                fprintf(pf, "%x %u\n", i * 2, profile[i]);
        if (pf)
            fclose(pf);
    }
    if (pty_link)
        unlink(pty_link);
    return state == cpu_Crashed ? 1 : 0;
}
