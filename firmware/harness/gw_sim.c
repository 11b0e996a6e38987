/*
 * gw_sim: run the gridwalk firmware ELF in simavr (the MCU and clock of toolchain.mk) with a
 * virtual PCA9685 on the TWI bus and capture the UART.
 *
 *   gw_sim FIRMWARE.elf [options]
 *     --trace FILE        PWM trace CSV: burst,t_ms,channel,counts (one row per LED channel written)
 *     --log FILE          the serial output, as received
 *     --summary FILE      JSON summary: end state, times, PCA9685 setup, serial lines with times
 *     --limit-ms MS       stop after MS simulated milliseconds (default 1800000)
 *     --send MS:TEXT      type TEXT (plus "\n") into the UART at MS simulated ms; repeatable
 *     --addr A            7-bit I2C address of the virtual PCA9685 (default 0x40)
 *     --fail-after N      the device stops answering (NACK) after N pose bursts
 *     --fail-for K        ... and answers again after K refused transactions (default: never again)
 *     --millis-start V    set the Arduino core's timer0_millis to V right after start-up
 *     --end-on-line TEXT  end the run (end "done") 50 ms after the firmware prints the line TEXT
 *     --reset-at MS       reset the MCU at MS simulated ms (reset pin, DTR auto-reset, brown-out): SRAM,
 *                         EEPROM and the PCA9685 keep their contents; repeatable
 *     --power-cycle-at MS power lost and back at MS: SRAM cleared, the PCA9685 back to its power-on state
 *                         (EEPROM kept); repeatable
 *     --pin-low MS:PIN:DUR  hold Arduino pin PIN low for DUR ms from MS (a push button to GND); repeatable
 *     --watch-pin PIN     record the level of Arduino pin PIN (e.g. the PCA9685's OE) in the summary
 *     --eeprom FILE       the EEPROM's 1024 bytes: read at start if FILE exists, written at the end
 *     --pty               the UART on a pseudo-terminal: its path is the first line on stdout
 *                         ("pty /dev/pts/N"); runs until SIGTERM/SIGINT or --limit-ms
 *     --realtime F        never run faster than F x real time (pty use; 0 = as fast as it goes)
 *
 * Like the UNO's Optiboot, every start (power-on, injected reset, watchdog reset) leaves MCUSR = 0 and the
 * watchdog off when the sketch begins: no test can pass on MCUSR while a real board would restart.
 * Deterministic: no real-time sleeping (simavr's sleep callback is replaced), the host
 * clock is only read to report the simulation speed. The run ends when the firmware
 * sleeps with interrupts off (simavr's cpu_Done), crashes, or at the time limit.
 */
#define _GNU_SOURCE  /* posix_openpt, ptsname, cfmakeraw */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>
#include <time.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <termios.h>
#include <unistd.h>

#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/avr_twi.h>
#include <simavr/avr_uart.h>
#include <simavr/avr_eeprom.h>
#include <simavr/avr_ioport.h>

/* The board: the Makefile passes the MCU name and clock of firmware/toolchain.mk (GW_SIM_MCU, F_CPU_HZ). */
#if !defined(GW_SIM_MCU) || !defined(F_CPU_HZ)
#error "build gw_sim with the firmware Makefile (make harness): it passes the MCU and clock of toolchain.mk"
#endif
#define MAX_SENDS 32
#define MAX_RESETS 16
#define MAX_PINS 16
#define MAX_PIN_CHANGES 256
#define MCUSR_ADDR 0x54   /* ATmega328P MCUSR (I/O 0x34) in data space */
#define WDTCSR_ADDR 0x60
#define MAX_LINES 4096
#define LINE_MAX_LEN 120

static avr_t *avr;

/* ---------------- virtual PCA9685 ---------------- */
typedef struct {
    uint8_t addr7;
    uint8_t reg[256];
    uint8_t selected;      /* addressed for write in this transaction */
    uint8_t have_pointer;  /* first data byte (register pointer) received */
    uint8_t ptr;
    uint8_t led_touched[16];
    int led_writes;        /* LED bytes written in this transaction */
    long bursts;           /* transactions that wrote LED registers */
    long transactions;
    long fail_after;       /* -1: never */
    long fail_for;         /* -1: forever */
    int failing;
    long fail_transactions; /* transactions refused while failing */
    long all_led_off_writes; /* ALL_LED_OFF_H written with its full-off bit */
    long nacks;
    long prescale_writes;
    long sleep_violations; /* PRESCALE written while not in SLEEP */
    avr_irq_t *irq;
    FILE *trace;
} pca_t;

static pca_t pca;

/* Power-on register state of a PCA9685 (datasheet): asleep, ALLCALL, totem pole, 200 Hz, every output off. */
static void pca_power_on(void)
{
    memset(pca.reg, 0, sizeof pca.reg);
    pca.reg[0x00] = 0x11;   /* SLEEP | ALLCALL */
    pca.reg[0x01] = 0x04;   /* OUTDRV */
    pca.reg[0xFE] = 0x1E;   /* 200 Hz */
    for (int ch = 0; ch < 16; ch++) pca.reg[0x06 + 4 * ch + 3] = 0x10;  /* LEDn_OFF_H: full off */
    pca.selected = 0;
    pca.have_pointer = 0;
    pca.led_writes = 0;
}

static uint64_t cycle_base;  /* cycles before the last MCU reset (simavr restarts its count at a reset) */
static double now_ms(void) { return (double)(cycle_base + avr->cycle) * 1000.0 / (double)F_CPU_HZ; }

static void pca_reply_ack(int ack)
{
    avr_raise_irq(pca.irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, pca.addr7 << 1, ack ? 1 : 0));
}

static void pca_end_transaction(void)
{
    if (pca.selected && pca.led_writes > 0) {
        double t = now_ms();
        for (int ch = 0; ch < 16; ch++) {
            if (!pca.led_touched[ch]) continue;
            const uint8_t *r = &pca.reg[0x06 + 4 * ch];
            unsigned on = r[0] | ((r[1] & 0x0F) << 8);
            unsigned off = r[2] | ((r[3] & 0x0F) << 8);
            int counts;
            if (r[3] & 0x10) counts = 0;            /* full off */
            else if (r[1] & 0x10) counts = 4096;    /* full on */
            else counts = (int)((off - on) & 0x0FFF);
            if (pca.trace) fprintf(pca.trace, "%ld,%.3f,%d,%d\n", pca.bursts, t, ch, counts);
        }
        pca.bursts++;
        if (pca.fail_after >= 0 && pca.bursts == pca.fail_after) pca.failing = 1;
    }
    pca.selected = 0;
    pca.have_pointer = 0;
    pca.led_writes = 0;
    memset(pca.led_touched, 0, sizeof pca.led_touched);
}

static void pca_write_byte(uint8_t v)
{
    if (!pca.have_pointer) {
        pca.ptr = v;
        pca.have_pointer = 1;
        return;
    }
    uint8_t r = pca.ptr;
    if (r == 0xFE) {
        pca.prescale_writes++;
        if (!(pca.reg[0x00] & 0x10)) pca.sleep_violations++;  /* the chip ignores it then */
        else pca.reg[r] = v;
    } else if (r == 0x00) {
        pca.reg[r] = v & ~0x80;  /* RESTART reads back as 0 after being written 1 */
    } else if (r >= 0xFA && r <= 0xFD) {
        /* ALL_LED_ON_L .. ALL_LED_OFF_H load that register of every channel (and read back as 0) */
        for (int ch = 0; ch < 16; ch++) {
            pca.reg[0x06 + 4 * ch + (r - 0xFA)] = v;
            pca.led_touched[ch] = 1;
        }
        pca.led_writes++;
        if (r == 0xFD && (v & 0x10)) pca.all_led_off_writes++;
    } else {
        pca.reg[r] = v;
    }
    if (r >= 0x06 && r < 0x06 + 64) {
        pca.led_touched[(r - 0x06) / 4] = 1;
        pca.led_writes++;
    }
    if (pca.reg[0x00] & 0x20) {  /* AI: auto-increment (wraps within the register file) */
        if (pca.ptr == 0x45) pca.ptr = 0x00;      /* end of LED15: real chip rolls to 0 */
        else pca.ptr++;
    }
}

static void pca_twi_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    avr_twi_msg_irq_t m;
    m.u.v = value;
    if (m.u.twi.msg & TWI_COND_STOP) {
        pca_end_transaction();
    }
    if (m.u.twi.msg & TWI_COND_START) {
        if (pca.selected) pca_end_transaction();  /* repeated start */
        pca.transactions++;
        if ((m.u.twi.addr >> 1) == pca.addr7) {
            if (pca.failing) {
                pca.nacks++;
                pca.fail_transactions++;
                if (pca.fail_for >= 0 && pca.fail_transactions >= pca.fail_for) pca.failing = 0;
                return;  /* no ACK: the master sees a NACK */
            }
            pca.selected = (m.u.twi.addr & 1) ? 2 : 1;
            pca_reply_ack(1);
        }
        return;
    }
    if (pca.selected == 1 && (m.u.twi.msg & TWI_COND_WRITE)) {
        if (pca.failing) { pca.nacks++; return; }
        pca_write_byte(m.u.twi.data);
        pca_reply_ack(1);
    } else if (pca.selected == 2 && (m.u.twi.msg & TWI_COND_READ)) {
        uint8_t v = (pca.ptr >= 0xFA && pca.ptr <= 0xFD) ? 0 : pca.reg[pca.ptr];
        avr_raise_irq(pca.irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, pca.addr7 << 1, v));
        if (pca.reg[0x00] & 0x20) {
            if (pca.ptr == 0x45) pca.ptr = 0x00;
            else pca.ptr++;
        }
    }
}

/* ---------------- UART ---------------- */
typedef struct { double t_ms; char text[LINE_MAX_LEN]; } line_t;
static line_t lines[MAX_LINES];
static int nlines;
static char cur[LINE_MAX_LEN];
static int curlen;
static FILE *serial_log;
static long uart_bytes;
static const char *end_line;      /* --end-on-line */
static double end_at_ms = -1.0;   /* when the run ends because of it */
static int pty_fd = -1;           /* --pty: master side */
static uint8_t pty_out[4096];
static size_t pty_out_len;

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    uint8_t c = (uint8_t)value;
    uart_bytes++;
    if (serial_log) fputc(c, serial_log);
    if (pty_fd >= 0 && pty_out_len < sizeof pty_out) pty_out[pty_out_len++] = c;
    /* link frames (docs/protocol.md: 0xA5, length, seq, type, payload, 2 CRC bytes) are not text lines */
    static int frame_left = -1;  /* bytes of the frame still to skip; -2: the length byte comes next */
    if (frame_left == -2) { frame_left = c + 4; return; }
    if (frame_left > 0) { frame_left--; return; }
    if (c == 0xA5) { frame_left = -2; return; }
    if (c == '\r') return;
    if (c == '\n') {
        if (end_line && end_at_ms < 0 && curlen == (int)strlen(end_line) && !memcmp(cur, end_line, (size_t)curlen))
            end_at_ms = now_ms() + 50.0;
        if (nlines < MAX_LINES) {
            lines[nlines].t_ms = now_ms();
            memcpy(lines[nlines].text, cur, (size_t)curlen);
            lines[nlines].text[curlen] = 0;
            nlines++;
        }
        curlen = 0;
        return;
    }
    if (curlen < LINE_MAX_LEN - 1) cur[curlen++] = (char)c;
}

typedef struct { double at_ms; char text[256]; size_t pos; int armed; } send_t;
static send_t sends[MAX_SENDS];
static int nsends;
static int uart_xoff;

static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    uart_xoff = 0;
}
static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    uart_xoff = 1;
}

/* one byte per call, re-armed every 100 us (a byte at 115200 baud takes about 87 us) */
static avr_cycle_count_t send_timer(struct avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    send_t *s = (send_t *)param;
    if (s->pos < strlen(s->text)) {
        if (!uart_xoff) {
            avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                          (uint8_t)s->text[s->pos]);
            s->pos++;
        }
        return when + F_CPU_HZ / 10000;
    }
    return 0;
}

/* ---------------- pty, resets, EEPROM ---------------- */
static uint8_t pty_in[1024];
static size_t pty_in_len, pty_in_pos;
static double realtime;            /* --realtime factor, 0: unthrottled */
static struct timespec wall0;
static volatile sig_atomic_t stop_flag;
static long resets_done;

static void on_signal(int sig) { (void)sig; stop_flag = 1; }

static double wall_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - wall0.tv_sec) * 1e3 + (double)(t.tv_nsec - wall0.tv_nsec) * 1e-6;
}

static void pty_flush(void)
{
    size_t done = 0;
    while (done < pty_out_len) {
        ssize_t n = write(pty_fd, pty_out + done, pty_out_len - done);
        if (n <= 0) break;  /* nobody reads the other side: the bytes are lost, as on a real line */
        done += (size_t)n;
    }
    pty_out_len = 0;
}

/* every 87 us (one byte at 115200 baud): one byte from the host into the UART, output to the host */
static avr_cycle_count_t pty_timer(struct avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a; (void)param;
    static unsigned tick;
    if (pty_out_len) pty_flush();
    if (pty_in_pos >= pty_in_len && (++tick % 12) == 0) {  /* poll the host about every ms */
        ssize_t n = read(pty_fd, pty_in, sizeof pty_in);
        pty_in_len = n > 0 ? (size_t)n : 0;
        pty_in_pos = 0;
    }
    if (pty_in_pos < pty_in_len && !uart_xoff) {
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), pty_in[pty_in_pos++]);
    }
    if (realtime > 0 && (tick % 64) == 0) {
        double ahead = now_ms() / realtime - wall_ms();
        if (ahead > 1.0) {
            struct timespec d = {0, (long)(ahead * 1e6)};
            nanosleep(&d, NULL);
        }
    }
    return when + F_CPU_HZ / 11520;
}

static int open_pty(void)
{
    int fd = posix_openpt(O_RDWR | O_NOCTTY);
    if (fd < 0 || grantpt(fd) || unlockpt(fd)) { perror("gw_sim: pty"); exit(2); }
    const char *name = ptsname(fd);
    int slave = open(name, O_RDWR | O_NOCTTY);  /* raw mode, held open so the host may come and go */
    struct termios t;
    if (slave < 0 || tcgetattr(slave, &t)) { perror(name); exit(2); }
    cfmakeraw(&t);
    cfsetispeed(&t, B115200);
    cfsetospeed(&t, B115200);
    tcsetattr(slave, TCSANOW, &t);
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    printf("pty %s\n", name);
    fflush(stdout);
    return fd;
}

static double reset_at[MAX_RESETS];
static int reset_power[MAX_RESETS];  /* 1: a power cycle */
static int nresets;
/* every reset that happened, for the summary: time and kind (reset, power, watchdog) */
static double reset_log_t[MAX_RESETS * 2];
static const char *reset_log_kind[MAX_RESETS * 2];
static int nreset_log;

static void log_reset(const char *kind)
{
    if (nreset_log < MAX_RESETS * 2) {
        reset_log_t[nreset_log] = now_ms();
        reset_log_kind[nreset_log++] = kind;
    }
}

/* pins: presses (low then high again) and one watched pin */
typedef struct { double at_ms; int pin; int level; int done; } pin_event_t;
static pin_event_t pin_events[MAX_PINS * 2];
static int npin_events;
static int watch_pin = -1;
typedef struct { double t_ms; int level; } pin_change_t;
static pin_change_t pin_changes[MAX_PIN_CHANGES];
static int npin_changes;

/* Arduino pin -> (port letter, bit) on the UNO */
static void pin_port(int pin, char *port, int *bit)
{
    if (pin < 8) { *port = 'D'; *bit = pin; }
    else if (pin < 14) { *port = 'B'; *bit = pin - 8; }
    else { *port = 'C'; *bit = pin - 14; }
}

static avr_irq_t *pin_irq(int pin)
{
    char port; int bit;
    pin_port(pin, &port, &bit);
    return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
}

static void pin_watch_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    if (npin_changes < MAX_PIN_CHANGES &&
        (npin_changes == 0 || pin_changes[npin_changes - 1].level != (int)(value & 1))) {
        pin_changes[npin_changes].t_ms = now_ms();
        pin_changes[npin_changes].level = (int)(value & 1);
        npin_changes++;
    }
}

static avr_cycle_count_t pin_timer(struct avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a; (void)when;
    pin_event_t *e = (pin_event_t *)param;
    e->done = 1;
    avr_raise_irq(pin_irq(e->pin), e->level);
    return 0;
}

/* (re)arms the pin events still to come (a reset drops simavr's timers) */
static void schedule_pins(void)
{
    for (int i = 0; i < npin_events; i++) {
        if (pin_events[i].done) continue;
        double rel = pin_events[i].at_ms - now_ms();
        avr_cycle_count_t at = rel > 0 ? (avr_cycle_count_t)(rel * (F_CPU_HZ / 1000)) : 1;
        avr_cycle_timer_register(avr, at < 1 ? 1 : at, pin_timer, &pin_events[i]);
    }
}

/* What Optiboot does before it starts the sketch: MCUSR cleared (it reads and clears it), watchdog off. */
static void optiboot(void)
{
    avr->data[MCUSR_ADDR] = 0;
    avr->data[WDTCSR_ADDR] = 0;
}

static int next_reset;

static void uart_setup(void);
static void schedule_sends(void);

/* After simavr has reset the MCU (here or by its watchdog): what survives, and the timers again. */
static void after_reset(void)
{
    optiboot();
    resets_done++;
    uart_setup();
    schedule_sends();
    schedule_pins();
    if (pty_fd >= 0) avr_cycle_timer_register(avr, F_CPU_HZ / 11520, pty_timer, NULL);
}

/* The reset pin: registers and I/O reset, SRAM (.noinit), EEPROM and the PCA9685 kept, timers cleared; a power
   cycle also clears the SRAM and starts the PCA9685 over. Called from the run loop, never from inside a simavr
   callback. */
static void do_reset(int power)
{
    log_reset(power ? "power" : "reset");
    if (power) {
        pca_power_on();
        memset(avr->data + 0x100, 0, avr->ramend + 1 - 0x100);
    }
    uint64_t before = avr->cycle;
    avr_reset(avr);
    cycle_base += before - avr->cycle;
    after_reset();
}

static void eeprom_io(const char *path, int save)
{
    static uint8_t buf[1024];
    avr_eeprom_desc_t d = {.ee = NULL, .offset = 0, .size = sizeof buf};
    if (save) {
        avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d);
        FILE *f = fopen(path, "wb");
        if (!f || !d.ee || fwrite(d.ee, 1, sizeof buf, f) != sizeof buf) { perror(path); exit(2); }
        fclose(f);
        return;
    }
    FILE *f = fopen(path, "rb");
    if (!f) return;  /* a new robot: erased EEPROM */
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    if (n != sizeof buf) { fprintf(stderr, "gw_sim: %s is not a 1024-byte EEPROM image\n", path); exit(2); }
    d.ee = buf;
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
}

static void uart_setup(void)
{
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
}

/* (re)arms the typed inputs not yet sent, at their absolute simulated times */
static void schedule_sends(void)
{
    for (int i = 0; i < nsends; i++) {
        if (sends[i].pos >= strlen(sends[i].text)) continue;
        double rel = sends[i].at_ms - now_ms();
        avr_cycle_count_t at = rel > 0 ? (avr_cycle_count_t)(rel * (F_CPU_HZ / 1000)) : 1;
        avr_cycle_timer_register(avr, at < 1 ? 1 : at, send_timer, &sends[i]);
    }
}

/* ---------------- run ---------------- */
static void no_sleep(avr_t *a, avr_cycle_count_t howlong) { (void)a; (void)howlong; }

static uint32_t millis_addr;  /* data-space address of timer0_millis, 0 if unknown */
static uint32_t millis_start;
static int millis_set;

static avr_cycle_count_t millis_timer(struct avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)when; (void)param;
    if (millis_addr) {
        for (int i = 0; i < 4; i++) a->data[millis_addr + i] = (uint8_t)(millis_start >> (8 * i));
    }
    return 0;
}

static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        if (*s == '"' || *s == '\\') fprintf(f, "\\%c", *s);
        else if ((unsigned char)*s < 0x20 || (unsigned char)*s >= 0x7F) fprintf(f, "\\u%04x", (unsigned char)*s);
        else fputc(*s, f);
    }
    fputc('"', f);
}

static void usage(void)
{
    fprintf(stderr, "usage: gw_sim FIRMWARE.elf [--trace F] [--log F] [--summary F] [--limit-ms MS] "
                    "[--send MS:TEXT]... [--addr A] [--fail-after N [--fail-for K]] [--millis-start V] "
                    "[--end-on-line TEXT] [--reset-at MS]... [--power-cycle-at MS]... [--pin-low MS:PIN:DUR]... "
                    "[--watch-pin PIN] [--eeprom FILE] [--pty] [--realtime F]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *trace_path = NULL, *log_path = NULL, *summary_path = NULL, *eeprom_path = NULL;
    int use_pty = 0;
    double limit_ms = 1800000.0;
    memset(&pca, 0, sizeof pca);
    pca.addr7 = 0x40;
    pca.fail_after = -1;
    pca.fail_for = -1;
    pca_power_on();
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (!strcmp(a, "--trace") && v) { trace_path = v; i++; }
        else if (!strcmp(a, "--log") && v) { log_path = v; i++; }
        else if (!strcmp(a, "--summary") && v) { summary_path = v; i++; }
        else if (!strcmp(a, "--limit-ms") && v) { limit_ms = atof(v); i++; }
        else if (!strcmp(a, "--addr") && v) { pca.addr7 = (uint8_t)strtol(v, NULL, 0); i++; }
        else if (!strcmp(a, "--fail-after") && v) { pca.fail_after = atol(v); i++; }
        else if (!strcmp(a, "--millis-start") && v) { millis_start = (uint32_t)strtoul(v, NULL, 0); millis_set = 1; i++; }
        else if (!strcmp(a, "--end-on-line") && v) { end_line = v; i++; }
        else if (!strcmp(a, "--eeprom") && v) { eeprom_path = v; i++; }
        else if (!strcmp(a, "--pty")) { use_pty = 1; }
        else if (!strcmp(a, "--realtime") && v) { realtime = atof(v); i++; }
        else if ((!strcmp(a, "--reset-at") || !strcmp(a, "--power-cycle-at")) && v) {
            if (nresets >= MAX_RESETS) usage();
            reset_power[nresets] = a[2] == 'p';
            reset_at[nresets++] = atof(v);
            i++;
        }
        else if (!strcmp(a, "--fail-for") && v) { pca.fail_for = atol(v); i++; }
        else if (!strcmp(a, "--pin-low") && v) {
            double at, dur; int pin;
            if (sscanf(v, "%lf:%d:%lf", &at, &pin, &dur) != 3 || pin < 0 || pin > 19 || npin_events + 2 > 2 * MAX_PINS)
                usage();
            pin_events[npin_events++] = (pin_event_t){at, pin, 0, 0};
            pin_events[npin_events++] = (pin_event_t){at + dur, pin, 1, 0};
            i++;
        }
        else if (!strcmp(a, "--watch-pin") && v) {
            watch_pin = atoi(v);
            if (watch_pin < 0 || watch_pin > 19) usage();
            i++;
        }
        else if (!strcmp(a, "--send") && v) {
            const char *colon = strchr(v, ':');
            if (!colon || nsends >= MAX_SENDS) usage();
            sends[nsends].at_ms = atof(v);
            snprintf(sends[nsends].text, sizeof sends[nsends].text, "%s\n", colon + 1);
            nsends++;
            i++;
        }
        else if (a[0] != '-' && !elf) elf = a;
        else usage();
    }
    if (!elf) usage();

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "gw_sim: cannot read %s\n", elf);
        return 2;
    }
    avr = avr_make_mcu_by_name(GW_SIM_MCU);
    if (!avr) { fprintf(stderr, "gw_sim: no " GW_SIM_MCU " core\n"); return 2; }
    avr_init(avr);
    avr->log = 0;
    fw.frequency = F_CPU_HZ;
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU_HZ;
    avr->sleep = no_sleep;

    for (uint32_t i = 0; i < fw.symbolcount; i++) {
        if (fw.symbol[i] && !strcmp(fw.symbol[i]->symbol, "timer0_millis"))
            millis_addr = fw.symbol[i]->addr - 0x800000;
    }
    if (millis_set) {
        if (!millis_addr) { fprintf(stderr, "gw_sim: timer0_millis not found in %s\n", elf); return 2; }
        avr_cycle_timer_register(avr, F_CPU_HZ / 2000, millis_timer, NULL);  /* at 0.5 ms */
    }

    if (trace_path) {
        pca.trace = fopen(trace_path, "w");
        if (!pca.trace) { perror(trace_path); return 2; }
        fprintf(pca.trace, "burst,t_ms,channel,counts\n");
    }
    if (log_path) {
        serial_log = fopen(log_path, "wb");
        if (!serial_log) { perror(log_path); return 2; }
    }

    static const char *pca_names[2] = { "8<pca.in", "32>pca.out" };
    pca.irq = avr_alloc_irq(&avr->irq_pool, 0, 2, pca_names);
    avr_irq_register_notify(pca.irq + TWI_IRQ_OUTPUT, pca_twi_hook, NULL);
    avr_connect_irq(pca.irq + TWI_IRQ_INPUT, avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
    avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT), pca.irq + TWI_IRQ_OUTPUT);

    uart_setup();
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), uart_xon_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), uart_xoff_hook, NULL);
    schedule_sends();
    schedule_pins();
    if (watch_pin >= 0) avr_irq_register_notify(pin_irq(watch_pin), pin_watch_hook, NULL);
    optiboot();

    if (eeprom_path) eeprom_io(eeprom_path, 0);
    for (int i = 1; i < nresets; i++)  /* in time order */
        for (int j = i; j > 0 && reset_at[j] < reset_at[j - 1]; j--) {
            double t = reset_at[j]; reset_at[j] = reset_at[j - 1]; reset_at[j - 1] = t;
            int k = reset_power[j]; reset_power[j] = reset_power[j - 1]; reset_power[j - 1] = k;
        }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    clock_gettime(CLOCK_MONOTONIC, &wall0);
    if (use_pty) {
        pty_fd = open_pty();
        avr_cycle_timer_register(avr, F_CPU_HZ / 11520, pty_timer, NULL);
    }

    struct timespec w0, w1;
    clock_gettime(CLOCK_MONOTONIC, &w0);
    avr_cycle_count_t limit = (avr_cycle_count_t)(limit_ms * (F_CPU_HZ / 1000));
    int state = cpu_Running;
    uint64_t reset_cycle = nresets ? (uint64_t)(reset_at[0] * (F_CPU_HZ / 1000)) : UINT64_MAX;
    while (1) {
        state = avr_run(avr);
        if (avr->pc == avr->reset_pc && state == cpu_Running && avr->cycle > 0) {
            /* simavr's watchdog has just reset the MCU (inside avr_run) */
            log_reset("watchdog");
            after_reset();
        }
        if (state == cpu_Done || state == cpu_Crashed) break;
        if (cycle_base + avr->cycle >= limit) break;
        if (next_reset < nresets && cycle_base + avr->cycle >= reset_cycle) {
            do_reset(reset_power[next_reset]);
            next_reset++;
            reset_cycle = next_reset < nresets ? (uint64_t)(reset_at[next_reset] * (F_CPU_HZ / 1000)) : UINT64_MAX;
        }
        if (end_at_ms >= 0 && now_ms() >= end_at_ms) { state = cpu_Done; break; }
        if (stop_flag) break;
    }
    clock_gettime(CLOCK_MONOTONIC, &w1);
    double wall_s = (double)(w1.tv_sec - w0.tv_sec) + (double)(w1.tv_nsec - w0.tv_nsec) * 1e-9;
    double sim_ms = now_ms();
    if (pca.selected) pca_end_transaction();
    if (curlen > 0 && nlines < MAX_LINES) {  /* unterminated last line */
        lines[nlines].t_ms = sim_ms;
        memcpy(lines[nlines].text, cur, (size_t)curlen);
        lines[nlines].text[curlen] = 0;
        nlines++;
    }
    const char *end = state == cpu_Done ? "done" : state == cpu_Crashed ? "crashed"
                    : stop_flag ? "stopped" : "time_limit";
    if (pty_fd >= 0) pty_flush();
    if (eeprom_path) eeprom_io(eeprom_path, 1);

    if (pca.trace) fclose(pca.trace);
    if (serial_log) fclose(serial_log);
    FILE *s = summary_path ? fopen(summary_path, "w") : NULL;
    if (summary_path && !s) { perror(summary_path); return 2; }
    if (s) {
        fprintf(s, "{\n  \"end\": \"%s\",\n  \"sim_ms\": %.3f,\n  \"wall_s\": %.4f,\n", end, sim_ms, wall_s);
        fprintf(s, "  \"speed_vs_real_time\": %.2f,\n", wall_s > 0 ? sim_ms / 1000.0 / wall_s : 0.0);
        fprintf(s, "  \"pca9685\": {\"addr\": %d, \"mode1\": %d, \"mode2\": %d, \"prescale\": %d, "
                   "\"prescale_writes\": %ld, \"prescale_ignored\": %ld, \"bursts\": %ld, "
                   "\"transactions\": %ld, \"nacks\": %ld, \"fail_transactions\": %ld, "
                   "\"all_led_off_writes\": %ld},\n",
                pca.addr7, pca.reg[0], pca.reg[1], pca.reg[0xFE], pca.prescale_writes,
                pca.sleep_violations, pca.bursts, pca.transactions, pca.nacks, pca.fail_transactions,
                pca.all_led_off_writes);
        fprintf(s, "  \"reset_log\": [");
        for (int i = 0; i < nreset_log; i++)
            fprintf(s, "%s{\"t_ms\": %.3f, \"kind\": \"%s\"}", i ? ", " : "", reset_log_t[i], reset_log_kind[i]);
        fprintf(s, "],\n  \"pin_changes\": [");
        for (int i = 0; i < npin_changes; i++)
            fprintf(s, "%s{\"t_ms\": %.3f, \"level\": %d}", i ? ", " : "", pin_changes[i].t_ms, pin_changes[i].level);
        fprintf(s, "],\n");
        fprintf(s, "  \"uart_bytes\": %ld,\n  \"resets\": %ld,\n  \"lines\": [", uart_bytes, resets_done);
        for (int i = 0; i < nlines; i++) {
            fprintf(s, "%s\n    {\"t_ms\": %.3f, \"text\": ", i ? "," : "", lines[i].t_ms);
            json_str(s, lines[i].text);
            fputc('}', s);
        }
        fprintf(s, "\n  ]\n}\n");
        fclose(s);
    }
    fprintf(stderr, "gw_sim: end=%s sim=%.1f ms wall=%.3f s bursts=%ld lines=%d\n",
            end, sim_ms, wall_s, pca.bursts, nlines);
    return state == cpu_Crashed ? 3 : 0;
}
