// Sequential pulses: the compare-A interrupt ends servo i's pulse and starts servo i+1's in the
// same instant, so each width is the distance between two compare matches (exact to the 0.5 us
// tick, plus equal interrupt latency on both edges). After the last servo the frame idles until
// 20 ms after it began. Six pulses of at most 2.5 ms always fit in the frame.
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
        OCR1A = 100;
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
    uint16_t now = OCR1A;  // the scheduled instant, not TCNT1: no drift from latency
    if (slot < COUNT) *port[slot] &= (uint8_t)~mask[slot];
    slot = slot >= COUNT ? 0 : (uint8_t)(slot + 1);
    if (slot == 0) frame_start = now;
    if (slot == COUNT) {
        OCR1A = frame_start + FRAME_TICKS;
        return;
    }
    if (enabled) *port[slot] |= mask[slot];
    OCR1A = now + ticks[slot];
}
