// Sequential pulses: the compare-A interrupt ends servo i's pulse and starts servo i+1's in the
// same instant, so each width is the distance between two edge instants. The interrupt is
// scheduled EARLY ticks ahead and spins on TCNT1 until the exact instant, so a millis() or UART
// interrupt that delays it by up to EARLY does not stretch one pulse and shorten the next.
// After the last servo the frame idles until 20 ms after it began. Six pulses of at most 2.5 ms
// always fit in the frame.
#include "servo_pulses.h"

#include <Arduino.h>
#include <avr/interrupt.h>
#include <util/atomic.h>

namespace {
volatile uint8_t* port[servo_pulses::COUNT];
uint8_t mask[servo_pulses::COUNT];
volatile uint16_t ticks[servo_pulses::COUNT];
volatile bool enabled = false;
uint8_t slot = servo_pulses::COUNT;  // COUNT = the idle gap at the end of a frame
uint16_t frame_start = 0;
uint16_t edge = 0;       // the instant of the next edge, in TCNT1 ticks
const uint16_t EARLY = 40;  // 20 us
}  // namespace

namespace servo_pulses {

void begin(const uint8_t* pins) {
    for (uint8_t i = 0; i < COUNT; i++) {
        port[i] = portOutputRegister(digitalPinToPort(pins[i]));
        mask[i] = digitalPinToBitMask(pins[i]);
        ticks[i] = 3000;
        *port[i] &= (uint8_t)~mask[i];
        pinMode(pins[i], OUTPUT);
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        TCCR1A = 0;            // normal mode, no hardware compare outputs (pins 9/10 are GPIO)
        TCCR1B = _BV(CS11);    // clk/8: 2 MHz at 16 MHz
        TCNT1 = 0;
        frame_start = 0;
        edge = 200;
        OCR1A = edge - EARLY;
        TIFR1 = _BV(OCF1A);
        TIMSK1 = _BV(OCIE1A);
    }
}

void enable(bool on) { enabled = on; }

void set_ticks(uint8_t servo, uint16_t t) {
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { ticks[servo] = t; }
}

}  // namespace servo_pulses

ISR(TIMER1_COMPA_vect) {
    using namespace servo_pulses;
    uint16_t now = edge;
    while ((int16_t)(TCNT1 - now) < 0) {
    }
    if (slot < COUNT) *port[slot] &= (uint8_t)~mask[slot];
    slot = slot >= COUNT ? 0 : (uint8_t)(slot + 1);
    if (slot == 0) frame_start = now;
    if (slot == COUNT) {
        edge = frame_start + FRAME_TICKS;
    } else {
        if (enabled) *port[slot] |= mask[slot];
        edge = now + ticks[slot];
    }
    OCR1A = edge - EARLY;
}
