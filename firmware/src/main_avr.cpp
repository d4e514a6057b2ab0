// UNO entry points (Arduino core main() calls setup() then loop() forever): UART bytes and
// millis() into the Arm, its pulse widths into the Timer1 generator, the watchdog fed once per
// loop so a hung loop resets the board (which comes back Limp).
#include <Arduino.h>
#include <avr/eeprom.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "arm.h"
#include "robot_config.h"
#include "servo_pulses.h"

#ifndef ARM_BAUD
#define ARM_BAUD 115200
#endif

// A watchdog reset leaves the watchdog running at its shortest period: stop it before the C
// runtime and the Arduino init() run, and re-arm it in setup().
extern "C" void wdt_early_off(void) __attribute__((naked, used, section(".init3")));
extern "C" void wdt_early_off(void) {
    MCUSR = 0;
    wdt_disable();
}

namespace {

class UartOut : public Output {
public:
    void write(uint8_t b) override { Serial.write(b); }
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

void copy_pulses() {
    servo_pulses::enable(arm.powered());
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) servo_pulses::set_ticks(ch, arm.pulse_ticks(ch));
}

// Sleep (idle mode: timers and UART keep running) until the next interrupt: the 1 ms millis()
// tick, a received byte or the servo timer. Saves power on the board and lets simavr skip the
// idle time instead of simulating a busy loop. sei; sleep runs the sleep before any interrupt,
// so a byte arriving between the check and the sleep still wakes us.
void idle_until_interrupt() {
    set_sleep_mode(SLEEP_MODE_IDLE);
    cli();
    if (Serial.available() > 0) {
        sei();
        return;
    }
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
}

}  // namespace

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
    Serial.begin(ARM_BAUD);
    servo_pulses::begin(rc::PIN);
    last_ms = millis();
    arm.begin(last_ms);
}

void loop() {
    wdt_reset();
    uint8_t buf[16];
    uint8_t n = 0;
    while (n < sizeof(buf) && Serial.available() > 0) buf[n++] = (uint8_t)Serial.read();
    uint32_t now = millis();
    if (n) arm.feed(buf, n, now);
    if (now != last_ms || n) {
        arm.tick(now);
        // the 32-bit pulse arithmetic only when something could have changed it
        if (n || arm.motion().moving() || was_moving) copy_pulses();
        was_moving = arm.motion().moving();
        last_ms = now;
    }
    idle_until_interrupt();
}
