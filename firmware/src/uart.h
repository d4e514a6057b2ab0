// The UNO's UART (USART0) without the Arduino core's HardwareSerial: a receive interrupt that
// takes the realtime bytes (`!` `?` Ctrl-X) out of the stream at once, a 63-byte receive ring
// for the line bytes (the window the host may fill, `RX:63`), and an interrupt-driven 63-byte
// transmit ring. AVR only.
#ifndef ARMPENDANT_UART_H
#define ARMPENDANT_UART_H

#include <stdint.h>

// Defined by the main: called inside the receive interrupt with every realtime byte.
void uart_realtime(uint8_t b);

namespace uart {
void begin(uint32_t baud);  // 8N1, double speed, as HardwareSerial::begin sets it
bool available();           // line bytes waiting in the receive ring
uint8_t read(uint8_t* buf, uint8_t max);  // takes up to max line bytes; returns how many
void write(uint8_t b);      // waits while the transmit ring is full
uint8_t overruns();         // line bytes lost to a full ring since boot (wraps)
}  // namespace uart

#endif
