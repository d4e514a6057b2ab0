// UNO entry points (Arduino core main() calls setup() then loop() forever): UART bytes and
// millis() into the Arm, its pulse widths into the Timer1 generator, the watchdog fed once per
// loop so a hung loop resets the board (which comes back Limp).
//
// The UART is the firmware's own (uart.h), not the core's HardwareSerial: its receive
// interrupt hands the realtime bytes `!` `?` Ctrl-X to the Arm the moment they arrive, so they
// never wait behind (or get lost with) line bytes in the 63-byte ring.
#include <Arduino.h>
#include <avr/eeprom.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "arm.h"
#include "robot_config.h"
#include "servo_pulses.h"
#include "uart.h"

#ifndef ARM_BAUD
#define ARM_BAUD 115200
#endif

// The reset cause, saved before anything can clear it. .noinit: the C runtime zeroes .bss
// after .init3 (in .init4), so an ordinary variable would lose it.
uint8_t boot_mcusr __attribute__((section(".noinit")));

// Runs before the C runtime and the Arduino init(). A watchdog reset leaves the watchdog
// running at its shortest period: stop it (which needs WDRF clear, hence MCUSR = 0) and re-arm
// it in setup(). A bootloader that clears MCUSR itself (Optiboot 6 and later) passes its value
// in r2; r2 is used only when MCUSR reads 0 and r2 looks like reset flags.
extern "C" void wdt_early_off(void) __attribute__((naked, used, section(".init3")));
extern "C" void wdt_early_off(void) {
    uint8_t passed;
    __asm__ __volatile__("mov %0, r2" : "=r"(passed));
    uint8_t flags = MCUSR;
    if (!flags && !(passed & 0xF0)) flags = passed;
    boot_mcusr = flags;
    MCUSR = 0;
    wdt_disable();
}

namespace {

class UartOut : public Output {
public:
    void write(uint8_t b) override { uart::write(b); }
};

class EepromStorage : public Storage {
public:
    uint8_t read(uint16_t addr) override { return eeprom_read_byte((const uint8_t*)addr); }
    bool write(uint16_t addr, uint8_t v) override {
        wdt_reset();  // 3.4 ms per changed byte
        eeprom_update_byte((uint8_t*)addr, v);
        return eeprom_read_byte((const uint8_t*)addr) == v;
    }
};

UartOut uart_out;
EepromStorage eeprom_storage;
Arm arm(uart_out, eeprom_storage);
uint32_t last_ms;
bool was_moving = true;

// Widths first, then the enable: a pulse that starts in between must already have the new
// width (enabling first gave one pulse of the old, limp pose).
void copy_pulses() {
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) servo_pulses::set_ticks(ch, arm.pulse_ticks(ch));
    servo_pulses::enable(arm.powered());
}

bool settling() { return arm.motion().moving() || arm.trims_easing(); }

// Sleep (idle mode: timers and UART keep running) until the next interrupt: the 1 ms millis()
// tick, a received byte or the servo timer. Saves power on the board and lets simavr skip the
// idle time instead of simulating a busy loop. sei; sleep runs the sleep before any interrupt,
// so a byte arriving between the check and the sleep still wakes us.
void idle_until_interrupt() {
    set_sleep_mode(SLEEP_MODE_IDLE);
    cli();
    if (uart::available() || arm.realtime_pending()) {
        sei();
        return;
    }
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
}

}  // namespace

// Called by the receive interrupt for `!` `?` Ctrl-X (uart.cpp): only notes them in the Arm.
void uart_realtime(uint8_t b) { arm.realtime(b); }

#ifdef ARM_TEST_HOOKS
// A hung main loop, as a bug would hang it: interrupts stay on (the UART and servo timer keep
// running) but loop() never comes round again to feed the watchdog. noinline + used keep the
// symbol in the ELF, so a test can tell a hooked build from the shipped one.
__attribute__((noinline, used)) void arm_test_hang() {
    for (;;) __asm__ __volatile__("");
}
#endif

void setup() {
    wdt_enable(WDTO_1S);
    uart::begin(ARM_BAUD);
    servo_pulses::begin(rc::PIN);
    last_ms = millis();
    arm.begin(last_ms, reset_cause_from_flags(boot_mcusr));
}

void loop() {
    wdt_reset();
    uint32_t now = millis();
    bool acted = arm.realtime_pending();
    if (acted) arm.service(now);
    uint8_t buf[16];
    uint8_t n = 0;
    // No line bytes while a Ctrl-X waits: whatever follows it must not join the line it ends.
    // One byte per critical section: a long one would delay the servo timer's interrupt.
    while (n < sizeof(buf)) {
        uint8_t got = 0;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            if (!arm.reset_pending()) got = uart::read(buf + n, 1);
        }
        if (!got) break;
        n++;
    }
    if (n) arm.feed(buf, n, now);
    if (now != last_ms || n || acted) {
        arm.tick(now);
        // the 32-bit pulse arithmetic only when something could have changed it
        bool busy = settling();
        if (n || acted || busy || was_moving) copy_pulses();
        was_moving = busy;
        last_ms = now;
    }
    idle_until_interrupt();
}
