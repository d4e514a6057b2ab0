#include <doctest/doctest.h>

#include "harness.h"
#include "settings.h"

TEST_CASE("erased EEPROM gives the built-in defaults and reports invalid") {
    ArrayStorage st;
    Settings s;
    CHECK_FALSE(settings_load(st, &s));
    for (int i = 0; i < RC_CHANNELS; i++) {
        CHECK(s.trim_us[i] == 0);
        CHECK(s.min_dd[i] == rc::MIN_DD[i]);
        CHECK(s.max_dd[i] == rc::MAX_DD[i]);
    }
}

TEST_CASE("settings round-trip through EEPROM") {
    ArrayStorage st;
    Settings s;
    s.set_defaults();
    s.trim_us[2] = -37;
    s.min_dd[1] = -300;
    s.max_dd[5] = 800;
    REQUIRE(settings_save(st, s));
    Settings back;
    REQUIRE(settings_load(st, &back));
    CHECK(back.trim_us[2] == -37);
    CHECK(back.min_dd[1] == -300);
    CHECK(back.max_dd[5] == 800);
}

TEST_CASE("any corrupted EEPROM byte falls back to defaults") {
    ArrayStorage good;
    Settings s;
    s.set_defaults();
    s.trim_us[0] = 55;
    REQUIRE(settings_save(good, s));
    for (int i = 0; i < eeprom_layout::SIZE; i++) {
        for (int bit = 0; bit < 8; bit++) {
            ArrayStorage st = good;
            st.bytes[i] ^= (uint8_t)(1 << bit);
            Settings back;
            CHECK_FALSE(settings_load(st, &back));
            CHECK(back.trim_us[0] == 0);
        }
    }
}

TEST_CASE("a wrong layout version is not trusted") {
    ArrayStorage st;
    Settings s;
    s.set_defaults();
    s.trim_us[1] = 10;
    REQUIRE(settings_save(st, s));
    st.bytes[1] = eeprom_layout::VERSION + 1;
    // recompute the checksum so only the version is wrong
    st.bytes[eeprom_layout::SIZE - 1] = crc8((const char*)st.bytes.data(), eeprom_layout::SIZE - 1);
    Settings back;
    CHECK_FALSE(settings_load(st, &back));
    CHECK(back.trim_us[1] == 0);
}

TEST_CASE("a well-formed image with values outside the built-in limits is refused") {
    ArrayStorage st;
    Settings s;
    s.set_defaults();
    s.max_dd[0] = rc::MAX_DD[0] + 10;  // wider than the robot allows
    REQUIRE(settings_save(st, s));
    Settings back;
    CHECK_FALSE(settings_load(st, &back));
    CHECK(back.max_dd[0] == rc::MAX_DD[0]);
}

TEST_CASE("a failed EEPROM write is reported") {
    ArrayStorage st;
    st.fail_at = 5;
    Settings s;
    s.set_defaults();
    CHECK_FALSE(settings_save(st, s));
}
