#include "textio.h"

#include "fw_port.h"

uint8_t crc8_update(uint8_t crc, uint8_t byte) {
    crc ^= byte;
    for (uint8_t i = 0; i < 8; i++) {
        crc = (crc & 0x80) ? (uint8_t)((crc << 1) ^ 0x07) : (uint8_t)(crc << 1);
    }
    return crc;
}

uint8_t crc8(const char* s, uint8_t n) {
    uint8_t crc = 0;
    for (uint8_t i = 0; i < n; i++) crc = crc8_update(crc, (uint8_t)s[i]);
    return crc;
}

bool parse_deci(const char* s, uint8_t n, int32_t* out) {
    uint8_t i = 0;
    bool neg = false;
    if (i < n && (s[i] == '-' || s[i] == '+')) {
        neg = s[i] == '-';
        i++;
    }
    int32_t v = 0;
    uint8_t digits = 0;
    while (i < n && s[i] >= '0' && s[i] <= '9') {
        if (++digits > 7) return false;  // keeps v*10 far from int32 overflow
        v = v * 10 + (s[i] - '0');
        i++;
    }
    if (digits == 0) return false;
    v *= 10;
    if (i < n && s[i] == '.') {
        i++;
        if (i + 1 != n || s[i] < '0' || s[i] > '9') return false;  // exactly one decimal
        v += s[i] - '0';
        i++;
    }
    if (i != n) return false;
    *out = neg ? -v : v;
    return true;
}

namespace {
// Writes the digits of mag (tenths) in reverse into tmp; returns their count. Instantiated for
// uint16_t too: 16-bit division is several times cheaper on the AVR, and angles always fit.
template <typename T>
uint8_t reversed_digits(T mag, char* tmp) {
    uint8_t n = 0;
    uint8_t tenth = (uint8_t)(mag % 10);
    mag /= 10;
    if (tenth) {
        tmp[n++] = (char)('0' + tenth);
        tmp[n++] = '.';
    }
    do {
        tmp[n++] = (char)('0' + mag % 10);
        mag /= 10;
    } while (mag);
    return n;
}
}  // namespace

uint8_t format_deci(int32_t v, char* buf) {
    char tmp[12];
    uint32_t mag = v < 0 ? (uint32_t)(-(v + 1)) + 1 : (uint32_t)v;
    uint8_t n = mag <= 0xFFFF ? reversed_digits((uint16_t)mag, tmp) : reversed_digits(mag, tmp);
    uint8_t len = 0;
    if (v < 0) buf[len++] = '-';
    while (n) buf[len++] = tmp[--n];
    return len;
}

uint8_t hex_digit(uint8_t v) { return (uint8_t)(v < 10 ? '0' + v : 'A' + v - 10); }

void Output::put(const char* s) {
    while (*s) emit((uint8_t)*s++);
}

void Output::put_P(const char* s) {
    for (;;) {
        uint8_t b = FW_READ_BYTE(s++);
        if (!b) return;
        emit(b);
    }
}

void Output::put_char(char c) { emit((uint8_t)c); }

void Output::put_deci(int32_t v) {
    char buf[12];
    uint8_t n = format_deci(v, buf);
    for (uint8_t i = 0; i < n; i++) emit((uint8_t)buf[i]);
}

void Output::put_uint(uint32_t v) { put_deci((int32_t)(v * 10)); }

void Output::end_report() {
    uint8_t c = crc_;
    write('*');
    write(hex_digit(c >> 4));
    write(hex_digit(c & 15));
    write('\n');
}
