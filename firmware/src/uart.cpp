// USART0 receive and transmit interrupts. A realtime byte goes to uart_realtime() and never
// into the ring; Ctrl-X also empties the ring (the unread input it discards). A line byte that
// finds the ring full is lost (the host's character counting never lets that happen).
#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "arm.h"

namespace {
const uint8_t SIZE = 64;  // power of two; one slot stays free, so 63 bytes fit
const uint8_t MASK = SIZE - 1;
volatile uint8_t rx_buf[SIZE];
volatile uint8_t rx_head = 0, rx_tail = 0;  // head: written by the interrupt only
volatile uint8_t rx_lost = 0;
volatile uint8_t tx_buf[SIZE];
volatile uint8_t tx_head = 0, tx_tail = 0;  // tail: written by the interrupt only
}  // namespace

namespace uart {

void begin(uint32_t baud) {
    // U2X: (F_CPU / 4 / baud - 1) / 2, the divisor HardwareSerial picks (2.1 % fast at 115200)
    uint16_t ubrr = (uint16_t)((F_CPU / 4 / baud - 1) / 2);
    UCSR0A = _BV(U2X0);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

bool available() { return rx_head != rx_tail; }

uint8_t read(uint8_t* buf, uint8_t max) {
    uint8_t n = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {  // a Ctrl-X may empty the ring meanwhile
        while (n < max && rx_tail != rx_head) {
            buf[n++] = rx_buf[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1) & MASK);
        }
    }
    return n;
}

void write(uint8_t b) {
    uint8_t next = (uint8_t)((tx_head + 1) & MASK);
    while (next == tx_tail) {
        // full: the transmit interrupt drains it (interrupts are always on here)
    }
    tx_buf[tx_head] = b;
    tx_head = next;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { UCSR0B |= _BV(UDRIE0); }
}

uint8_t overruns() { return rx_lost; }

}  // namespace uart

ISR(USART_RX_vect) {
    uint8_t b = UDR0;
    if (Arm::is_realtime(b)) {
        if (b == 0x18) rx_tail = rx_head;
        uart_realtime(b);
        return;
    }
    uint8_t next = (uint8_t)((rx_head + 1) & MASK);
    if (next == rx_tail) {
        rx_lost++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
}

ISR(USART_UDRE_vect) {
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & MASK);
}
