// The project's own hobby-servo pulse generator (AVR only): Timer1 at 2 MHz (0.5 us ticks)
// drives the servos one after another, one pulse each per 20 ms frame.
#ifndef ARMPENDANT_SERVO_PULSES_H
#define ARMPENDANT_SERVO_PULSES_H

#include <stdint.h>

namespace servo_pulses {
const uint8_t COUNT = 6;
const uint16_t FRAME_TICKS = 40000;  // 20 ms = 50 Hz

void begin(const uint8_t* arduino_pins);  // pins low, Timer1 running, no pulses yet
void enable(bool on);                     // false: pins stay low (a limp arm)
void set_ticks(uint8_t servo, uint16_t ticks);  // pulse width in 0.5 us ticks
}  // namespace servo_pulses

#endif
