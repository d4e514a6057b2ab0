#include "settings.h"

#include "textio.h"

using namespace eeprom_layout;

void Settings::set_defaults() {
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        trim_us[i] = 0;
        min_dd[i] = rc::MIN_DD[i];
        max_dd[i] = rc::MAX_DD[i];
    }
}

bool Settings::valid() const {
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (trim_us[i] < -TRIM_MAX_US || trim_us[i] > TRIM_MAX_US) return false;
        if (min_dd[i] < rc::MIN_DD[i] || max_dd[i] > rc::MAX_DD[i]) return false;
        if (min_dd[i] > max_dd[i]) return false;
    }
    return true;
}

namespace {

// Serialised image: magic, version, trims, mins, maxes (int16 little-endian), crc8 of the rest.
void encode(const Settings& s, uint8_t* img) {
    uint8_t k = 0;
    img[k++] = MAGIC;
    img[k++] = VERSION;
    const int16_t* groups[3] = {s.trim_us, s.min_dd, s.max_dd};
    for (uint8_t g = 0; g < 3; g++) {
        for (uint8_t i = 0; i < RC_CHANNELS; i++) {
            uint16_t v = (uint16_t)groups[g][i];
            img[k++] = (uint8_t)(v & 0xFF);
            img[k++] = (uint8_t)(v >> 8);
        }
    }
    img[k] = crc8((const char*)img, k);
}

bool decode(const uint8_t* img, Settings* s) {
    if (img[0] != MAGIC || img[1] != VERSION) return false;
    if (crc8((const char*)img, SIZE - 1) != img[SIZE - 1]) return false;
    int16_t* groups[3] = {s->trim_us, s->min_dd, s->max_dd};
    uint8_t k = 2;
    for (uint8_t g = 0; g < 3; g++) {
        for (uint8_t i = 0; i < RC_CHANNELS; i++) {
            groups[g][i] = (int16_t)(img[k] | (uint16_t)img[k + 1] << 8);
            k += 2;
        }
    }
    return s->valid();
}

}  // namespace

bool settings_load(Storage& st, Settings* out) {
    uint8_t img[SIZE];
    for (uint8_t i = 0; i < SIZE; i++) img[i] = st.read(BASE + i);
    Settings s;
    if (decode(img, &s)) {
        *out = s;
        return true;
    }
    out->set_defaults();
    return false;
}

bool settings_save(Storage& st, const Settings& s) {
    uint8_t img[SIZE];
    encode(s, img);
    bool ok = true;
    for (uint8_t i = 0; i < SIZE; i++) ok = st.write(BASE + i, img[i]) && ok;
    for (uint8_t i = 0; i < SIZE; i++) ok = st.read(BASE + i) == img[i] && ok;
    return ok;
}
