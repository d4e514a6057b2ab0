// Host test doubles: a string output, an EEPROM array with fault injection, and a harness that
// sends protocol lines (checksum added) to an Arm with a fake millisecond clock.
#ifndef ARMPENDANT_HOST_HARNESS_H
#define ARMPENDANT_HOST_HARNESS_H

#include <cstdio>
#include <string>
#include <vector>

#include "arm.h"

struct StringOut : Output {
    std::string text;
    void write(uint8_t b) override { text.push_back((char)b); }
    std::string take() {
        std::string t;
        t.swap(text);
        return t;
    }
};

struct ArrayStorage : Storage {
    std::vector<uint8_t> bytes = std::vector<uint8_t>(1024, 0xFF);  // erased EEPROM
    int fail_at = -1;  // address whose writes do not stick
    uint8_t read(uint16_t a) override { return bytes.at(a); }
    bool write(uint16_t a, uint8_t v) override {
        if ((int)a == fail_at) return false;
        bytes.at(a) = v;
        return true;
    }
};

inline std::string with_crc(const std::string& body) {
    char hh[4];
    std::snprintf(hh, sizeof hh, "%02X", crc8(body.data(), (uint8_t)body.size()));
    return body + "*" + hh;
}

struct Harness {
    StringOut out;
    ArrayStorage eeprom;
    Arm arm{out, eeprom};
    uint32_t now = 1000;

    Harness() {
        arm.begin(now);
        out.take();
    }
    void bytes(const std::string& raw) {
        arm.feed((const uint8_t*)raw.data(), (uint8_t)raw.size(), now);
    }
    // Sends one line (checksum added unless raw) and returns everything the arm wrote.
    std::string send(const std::string& body) {
        bytes(with_crc(body) + "\n");
        return out.take();
    }
    std::string raw(const std::string& line) {
        bytes(line);
        return out.take();
    }
    void advance(uint32_t ms, uint32_t step = 1) {
        for (uint32_t t = 0; t < ms; t += step) {
            now += step;
            arm.tick(now);
        }
    }
    std::string status() { return raw("?"); }
    void power(const std::string& pose = "P 0 0 0 0 0 45") { send(pose); }
};

#endif
