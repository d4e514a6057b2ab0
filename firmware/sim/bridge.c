/*
 * simavr bridge: runs the armpendant firmware ELF as an ATmega328P at 16 MHz and connects its
 * UART to a pseudo-terminal, the way a UNO appears as /dev/ttyACM0.
 *
 *   simavr_bridge FIRMWARE.elf [--pins 3,5,6,9,10,11] [--stats]
 *
 * stdout (line-buffered side channel read by the tests):
 *   PTY /dev/pts/N          once, when the port is ready
 *   RESET <sim_ms>          the AVR was reset because the port was opened (DTR, as on a UNO:
 *                           MCUSR says reset pin, EXTRF)
 *   HWRESET <cause> <sim_ms>   the AVR was reset on a "RESET <cause>" line on stdin
 *   ESTOP <sim_us>          an E-stop byte `!` reaches the AVR's receive register then (the
 *                           UART delivers one byte per 10 bit times, 85 us at 115200 with U2X)
 *   CLOSE <sim_ms>          the last opener closed the port (a reopen before this line is
 *                           not seen as a new open)
 *   WDT <hex> <sim_ms>      the watchdog control register WDTCSR changed (0x0E: reset
 *                           enabled, 1 s period)
 *   WDRESET <sim_ms>        the AVR reset itself (its watchdog fired), not because of the port
 *   PULSE <pin> <us> <sim_ms>   a servo pin's high pulse width, printed when it differs by
 *                           0.5 us or more from the last one printed for that pin (and for the
 *                           first pulse after a reset)
 * stdin (optional, a pipe from the test), one command a line:
 *   RESET power-on|reset-pin|brown-out|watchdog   reset the AVR with that cause's flag in
 *                           MCUSR, as the hardware would leave it (simavr's own reset clears
 *                           MCUSR; its watchdog sets WDRF)
 *   AT <us> <hex bytes>     put these bytes on the AVR's UART <us> simulated microseconds after
 *                           the last reset (exact to the cycle: a test sweeps arrival phases)
 *   PACE 0|1                stop (0) or resume holding simulated time to the wall clock
 * Simulated time is held to wall-clock time (simavr alone runs faster than real time), so the
 * firmware's deadman and report periods mean what they say.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <stdarg.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <pty.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_eeprom.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_regbit.h"
#include "sim_cycle_timers.h"
#include "sim_io.h"

#define F_CPU 16000000u
#define MAX_SERVOS 8
#define SLICE_CYCLES 4000 /* simulated cycles between I/O checks (0.25 ms) */

static avr_t *avr;
static avr_irq_t *uart_in;
static int master = -1;
static int port_open = 0;
static int xoff = 0;
static int stats = 0; /* --stats: a "STAT <sim_ms> <wall_ms>" line every wall-clock second */
static uint64_t started, next_stat;
static const char *eeprom_file;
static volatile sig_atomic_t stopping = 0;
#define EEPROM_BYTES 1024

static void on_signal(int sig) {
    (void)sig;
    stopping = 1;
}

static void load_eeprom(void) {
    uint8_t buf[EEPROM_BYTES];
    FILE *f = fopen(eeprom_file, "rb");
    if (!f) return; /* no file yet: an erased EEPROM */
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    avr_eeprom_desc_t d = {.ee = buf, .offset = 0, .size = (uint32_t)n};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
}

static void save_eeprom(void) {
    static uint8_t buf[EEPROM_BYTES];
    avr_eeprom_desc_t d = {.ee = buf, .offset = 0, .size = EEPROM_BYTES};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &d);
    FILE *f = fopen(eeprom_file, "wb");
    if (!f || fwrite(buf, 1, EEPROM_BYTES, f) != EEPROM_BYTES) perror("bridge: saving EEPROM");
    if (f) fclose(f);
}

static uint8_t to_avr[512];
static size_t to_avr_len, to_avr_pos;
static uint8_t from_avr[8192];
static size_t from_avr_len;

struct servo {
    int pin;
    int high;
    avr_cycle_count_t rise;
    double last_us;
};
static struct servo servos[MAX_SERVOS];
static int n_servos;

static uint64_t wall_us(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

static unsigned long long sim_ms(void) { return (unsigned long long)(avr->cycle / (F_CPU / 1000)); }

static int pace = 1;
static avr_cycle_count_t reset_cycle;  /* avr->cycle at the last reset the bridge did */
static avr_cycle_count_t rx_free_cycle; /* when the UART has delivered every byte given to it */

/* The byte time of the AVR's UART as its registers set it: 10 bits of (UBRR+1)*8 or *16 cycles */
static avr_cycle_count_t uart_byte_cycles(void) {
    unsigned ubrr = avr->data[0xC4] | (unsigned)(avr->data[0xC5] & 0x0F) << 8;
    return 10u * (ubrr + 1) * ((avr->data[0xC0] & 0x02) ? 8u : 16u);
}

static void to_uart(uint8_t b) {
    avr_cycle_count_t start = avr->cycle > rx_free_cycle ? avr->cycle : rx_free_cycle;
    rx_free_cycle = start + uart_byte_cycles();
    if (b == '!') printf("ESTOP %llu\n", (unsigned long long)(rx_free_cycle / (F_CPU / 1000000u)));
    avr_raise_irq(uart_in, b);
}

static void pump_to_avr(void) {
    while (!xoff && to_avr_pos < to_avr_len) to_uart(to_avr[to_avr_pos++]);
    if (to_avr_pos == to_avr_len) to_avr_pos = to_avr_len = 0;
}

/* AT: bytes scheduled for an exact simulated instant */
static uint8_t at_bytes[128];
static size_t at_len;

static avr_cycle_count_t at_fire(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)a;
    (void)when;
    (void)param;
    for (size_t i = 0; i < at_len; i++) to_uart(at_bytes[i]);
    at_len = 0;
    return 0;
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    if (port_open && from_avr_len < sizeof from_avr) from_avr[from_avr_len++] = (uint8_t)value;
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    xoff = 0;
    pump_to_avr();
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    xoff = 1;
}

static void on_pin(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    struct servo *s = param;
    if (value && !s->high) {
        s->high = 1;
        s->rise = avr->cycle;
    } else if (!value && s->high) {
        s->high = 0;
        double us = (double)(avr->cycle - s->rise) * 1e6 / F_CPU;
        if (s->last_us < 0 || fabs(us - s->last_us) >= 0.5) {
            s->last_us = us;
            printf("PULSE %d %.1f %llu\n", s->pin, us, sim_ms());
        }
    }
}

/* simavr logs to stdout by default; stdout is the side channel, so its chatter goes to stderr. */
static void log_to_stderr(avr_t *a, const int level, const char *fmt, va_list ap) {
    if (level <= (a ? a->log : LOG_ERROR)) vfprintf(stderr, fmt, ap);
}

/* simavr's default sleep callback usleep()s for every short AVR sleep, which overshoots badly
 * on a loaded host; service_io() paces simulated time against the wall clock instead. */
static void no_sleep(avr_t *a, avr_cycle_count_t how_long) {
    (void)a;
    (void)how_long;
}

/* The firmware uses no external interrupts, but simavr polls a low INT0/INT1 pin (pin 3 is a
 * servo) on every cycle unless strict level triggering is off; avr_reset() turns it back on. */
static void no_level_polling(void) {
    avr_extint_set_strict_lvl_trig(avr, 0, 0);
    avr_extint_set_strict_lvl_trig(avr, 1, 0);
}

static void reset_servos(void) {
    for (int i = 0; i < n_servos; i++) {
        servos[i].high = 0;
        servos[i].last_us = -1;
    }
}

static void parse_pins(const char *list) {
    n_servos = 0;
    char *copy = strdup(list), *save = NULL;
    for (char *t = strtok_r(copy, ",", &save); t && n_servos < MAX_SERVOS;
         t = strtok_r(NULL, ",", &save)) {
        int pin = atoi(t);
        if (pin < 0 || pin > 13) {
            fprintf(stderr, "bridge: pin %d is not a UNO digital pin\n", pin);
            exit(2);
        }
        servos[n_servos++].pin = pin;
    }
    free(copy);
}

static void hook_pins(void) {
    for (int i = 0; i < n_servos; i++) {
        int pin = servos[i].pin;
        char port = pin < 8 ? 'D' : 'B'; /* UNO: D0..D7 = PORTD, D8..D13 = PORTB */
        int bit = pin < 8 ? pin : pin - 8;
        avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
        avr_irq_register_notify(irq, on_pin, &servos[i]);
    }
    reset_servos();
}

static void hook_uart(void) {
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_xoff, NULL);
}

static void open_pty(void) {
    struct termios tio;
    int slave;
    char name[128];
    memset(&tio, 0, sizeof tio);
    cfmakeraw(&tio);
    cfsetspeed(&tio, B115200);
    if (openpty(&master, &slave, name, &tio, NULL) < 0) {
        perror("bridge: openpty");
        exit(1);
    }
    close(slave); /* a closed slave shows as POLLHUP on the master: "port not open" */
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    printf("PTY %s\n", name);
}

/* Every avr_reset() calls the reset hook of each IO module: one of our own tells a reset the
 * bridge did (port opened) from one the AVR did by itself (the watchdog). The hook only notes
 * it; service_io() reports it and redoes the bridge's own per-reset setup, because modules
 * reset after ours (the external interrupts) would undo it. */
static int bridge_resetting = 0;
static volatile int self_reset_pending = 0;

static void on_any_reset(avr_io_t *io) {
    (void)io;
    if (!bridge_resetting) self_reset_pending = 1;
}

static avr_io_t reset_watch = {.kind = "bridge-reset-watch", .reset = on_any_reset};

/* A reset with its cause: the flag the hardware sets in MCUSR, after simavr's reset cleared it. */
static int reset_with_cause(const char *cause) {
    avr_regbit_t flag;
    if (!strcmp(cause, "power-on")) flag = avr->reset_flags.porf;
    else if (!strcmp(cause, "reset-pin")) flag = avr->reset_flags.extrf;
    else if (!strcmp(cause, "brown-out")) flag = avr->reset_flags.borf;
    else if (!strcmp(cause, "watchdog")) flag = avr->reset_flags.wdrf;
    else return -1;
    bridge_resetting = 1;
    avr_reset(avr);
    bridge_resetting = 0;
    avr_regbit_set(avr, flag);
    reset_cycle = avr->cycle;
    rx_free_cycle = 0;
    no_level_polling();
    reset_servos();
    return 0;
}

/* "RESET <cause>" lines from a test on stdin (only when stdin is a pipe). */
static char control[128];
static size_t control_len;
static int control_fd = -1;

static void read_control(void) {
    if (control_fd < 0) return;
    struct pollfd p = {.fd = control_fd, .events = POLLIN};
    if (poll(&p, 1, 0) <= 0) return;
    ssize_t n = read(control_fd, control + control_len, sizeof control - 1 - control_len);
    if (n <= 0) {
        control_fd = -1; /* the test closed it */
        return;
    }
    control_len += (size_t)n;
    char *nl;
    while ((nl = memchr(control, '\n', control_len))) {
        *nl = 0;
        if (!strncmp(control, "RESET ", 6)) {
            if (reset_with_cause(control + 6) == 0)
                printf("HWRESET %s %llu\n", control + 6, sim_ms());
            else
                fprintf(stderr, "bridge: unknown reset cause %s\n", control + 6);
        } else if (!strncmp(control, "PACE ", 5)) {
            pace = atoi(control + 5) != 0;
        } else if (!strncmp(control, "AT ", 3)) {
            char *hex = NULL;
            unsigned long long us = strtoull(control + 3, &hex, 10);
            at_len = 0;
            while (hex && *hex == ' ') hex++;
            for (; hex && hex[0] && hex[1] && at_len < sizeof at_bytes; hex += 2) {
                char pair[3] = {hex[0], hex[1], 0};
                at_bytes[at_len++] = (uint8_t)strtoul(pair, NULL, 16);
            }
            avr_cycle_count_t when = reset_cycle + us * (F_CPU / 1000000u);
            avr_cycle_timer_register(avr, when > avr->cycle ? when - avr->cycle : 1, at_fire, NULL);
        }
        control_len -= (size_t)(nl + 1 - control);
        memmove(control, nl + 1, control_len);
    }
    if (control_len == sizeof control - 1) control_len = 0;
}

#define WDTCSR_ADDR 0x60
static int last_wdtcsr = -1;

static void report_watchdog(void) {
    int v = avr->data[WDTCSR_ADDR];
    if (v != last_wdtcsr) {
        last_wdtcsr = v;
        printf("WDT 0x%02X %llu\n", v, sim_ms());
    }
}

/* Port open/close (DTR), bytes both ways, and holding simulated time to wall time. */
static void service_io(uint64_t *base_wall, avr_cycle_count_t *base_cycle) {
    struct pollfd p = {.fd = master, .events = POLLIN};
    if (self_reset_pending) {
        self_reset_pending = 0;
        no_level_polling();
        reset_servos();
        printf("WDRESET %llu\n", sim_ms());
    }
    report_watchdog();
    read_control();
    poll(&p, 1, 0);
    int open_now = !(p.revents & POLLHUP);
    if (open_now && !port_open) {
        tcflush(master, TCIOFLUSH);
        to_avr_len = to_avr_pos = from_avr_len = 0;
        xoff = 0;
        reset_with_cause("reset-pin");
        port_open = 1;
        *base_wall = wall_us();
        *base_cycle = avr->cycle;
        printf("RESET %llu\n", sim_ms());
    } else if (!open_now && port_open) {
        port_open = 0;
        from_avr_len = 0;
        printf("CLOSE %llu\n", sim_ms());
    }
    if (port_open && (p.revents & POLLIN) && to_avr_len < sizeof to_avr) {
        ssize_t n = read(master, to_avr + to_avr_len, sizeof to_avr - to_avr_len);
        if (n > 0) to_avr_len += (size_t)n;
    }
    pump_to_avr();
    if (port_open && from_avr_len) {
        ssize_t n = write(master, from_avr, from_avr_len);
        if (n > 0) {
            memmove(from_avr, from_avr + n, from_avr_len - (size_t)n);
            from_avr_len -= (size_t)n;
        }
    }
    uint64_t sim_us = (avr->cycle - *base_cycle) / (F_CPU / 1000000u);
    uint64_t real_us = wall_us() - *base_wall;
    if (stats && wall_us() >= next_stat) {
        next_stat = wall_us() + 1000000u;
        printf("STAT %llu %llu\n", sim_ms(), (unsigned long long)((wall_us() - started) / 1000u));
    }
    if (!pace) {
        *base_wall = wall_us();
        *base_cycle = avr->cycle;
    } else if (sim_us > real_us + 3000) {
        /* ahead of the wall clock: wait, in few long naps (each wake-up can come late on a
         * busy host), or until the host sends something */
        uint64_t ahead = sim_us - real_us;
        int ms = ahead > 12000 ? 10 : (int)(ahead / 1000) - 1;
        struct pollfd w = {.fd = master, .events = POLLIN};
        if (port_open) {
            poll(&w, 1, ms);
        } else {
            struct timespec ts = {0, (long)ms * 1000000L};
            nanosleep(&ts, NULL);
        }
    } else if (real_us > sim_us + 200000) {
        *base_wall = wall_us(); /* far behind (a loaded host): do not race to catch up */
        *base_cycle = avr->cycle;
    }
}

int main(int argc, char **argv) {
    const char *elf = NULL, *pins = "3,5,6,9,10,11";
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--eeprom") && i + 1 < argc) {
            eeprom_file = argv[++i];
        } else if (!strcmp(argv[i], "--stats")) {
            stats = 1;
        } else if (!strcmp(argv[i], "--pins") && i + 1 < argc) {
            pins = argv[++i];
        } else if (argv[i][0] != '-' && !elf) {
            elf = argv[i];
        } else {
            fprintf(stderr, "usage: %s FIRMWARE.elf [--pins 3,5,6,9,10,11] [--eeprom FILE] [--stats]\n", argv[0]);
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "usage: %s FIRMWARE.elf [--pins 3,5,6,9,10,11] [--eeprom FILE] [--stats]\n", argv[0]);
        return 2;
    }
    setvbuf(stdout, NULL, _IOLBF, 0);
    /* The emulated board keeps real-time deadlines (deadman, status period) while using a few
     * percent of a core; a slightly higher priority keeps a busy host from starving it. Without
     * the privilege this quietly does nothing. */
    if (setpriority(PRIO_PROCESS, 0, -5) != 0) errno = 0;
    avr_global_logger_set(log_to_stderr);
    parse_pins(pins);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "bridge: cannot read %s\n", elf);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "bridge: simavr has no atmega328p\n");
        return 1;
    }
    avr_init(avr);
    avr->log = 1;
    fw.frequency = F_CPU;
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU;
    avr->sleep = no_sleep;
    no_level_polling();
    if (eeprom_file) load_eeprom();
    hook_uart();
    hook_pins();
    avr_register_io(avr, &reset_watch);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    open_pty();
    struct stat st;
    if (fstat(0, &st) == 0 && S_ISFIFO(st.st_mode)) {
        control_fd = 0;
        fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);
    }

    uint64_t base_wall = started = wall_us();
    avr_cycle_count_t base_cycle = avr->cycle;
    while (!stopping) {
        avr_cycle_count_t until = avr->cycle + SLICE_CYCLES;
        while (avr->cycle < until) {
            int st = avr_run(avr);
            if (st == cpu_Done || st == cpu_Crashed) {
                fprintf(stderr, "bridge: AVR stopped (state %d)\n", st);
                return 1;
            }
        }
        service_io(&base_wall, &base_cycle);
    }
    if (eeprom_file) save_eeprom();
    return 0;
}
