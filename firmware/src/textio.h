// Text helpers of the protocol: CRC-8/SMBUS, one-decimal fixed-point numbers, and an output
// sink that appends the "*HH" checksum to arm-to-host report lines.
#ifndef ARMPENDANT_TEXTIO_H
#define ARMPENDANT_TEXTIO_H

#include <stdint.h>

// CRC-8, polynomial 0x07, init 0, no reflection, no final xor.
uint8_t crc8_update(uint8_t crc, uint8_t byte);
uint8_t crc8(const char* s, uint8_t n);
uint8_t hex_digit(uint8_t v);  // 0..15 -> '0'..'9', 'A'..'F'

// Parses "[+-]digits[.d]" (the whole token) into tenths; false on anything else.
bool parse_deci(const char* s, uint8_t n, int32_t* out);

// Writes v (tenths) as "-12.5" / "90" (trailing .0 omitted); returns the length (no NUL).
uint8_t format_deci(int32_t v, char* buf);

// Byte sink the firmware writes replies to (the UART on the AVR, a string in the tests).
class Output {
public:
    virtual void write(uint8_t byte) = 0;

    void put(const char* s);    // ordinary string
    void put_P(const char* s);  // FW_STR string (flash on the AVR)
    void put_deci(int32_t v);
    void put_field(const char* key_P, int32_t tenths) {  // "|KEY:" (FW_STR) then the number
        put_P(key_P);
        put_deci(tenths);
    }
    void put_uint(uint32_t v);
    void put_char(char c);
    // Report lines: begin, put..., end_report() appends "*HH\n" over the bytes since begin.
    void begin_report() { crc_ = 0; }
    void end_report();
    void newline() { write('\n'); }

protected:
    ~Output() {}

private:
    void emit(uint8_t b) {
        crc_ = crc8_update(crc_, b);
        write(b);
    }
    uint8_t crc_ = 0;
};

#endif
