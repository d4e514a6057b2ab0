// Servo trims and tightened limits, kept in EEPROM with a version and a checksum. Invalid or
// missing EEPROM contents fall back to the built-in defaults (robot_config.h).
#ifndef ARMPENDANT_SETTINGS_H
#define ARMPENDANT_SETTINGS_H

#include <stdint.h>

#include "robot_config.h"

// Byte storage (the AVR EEPROM, an array in the tests). write() returns false if the byte did
// not stick.
class Storage {
public:
    virtual uint8_t read(uint16_t addr) = 0;
    virtual bool write(uint16_t addr, uint8_t value) = 0;

protected:
    ~Storage() {}
};

struct Settings {
    int16_t trim_us[RC_CHANNELS];
    int16_t min_dd[RC_CHANNELS];
    int16_t max_dd[RC_CHANNELS];

    void set_defaults();
    bool valid() const;  // every value within its built-in range
};

namespace eeprom_layout {
const uint8_t MAGIC = 0xA7;
const uint8_t VERSION = 1;
const uint16_t BASE = 0;
const uint8_t SIZE = 2 + 3 * 2 * RC_CHANNELS + 1;  // magic, version, values, crc
const int16_t TRIM_MAX_US = 200;
}  // namespace eeprom_layout

// Loads settings; returns true if the EEPROM held a valid image, else fills in defaults.
bool settings_load(Storage& st, Settings* out);
// Writes the image and reads it back; false if any byte did not verify.
bool settings_save(Storage& st, const Settings& s);

#endif
