#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <cstring>
#include <string>

#include "textio.h"

TEST_CASE("crc8 check value of CRC-8/SMBUS") {
    CHECK(crc8("123456789", 9) == 0xF4);
    CHECK(crc8("", 0) == 0x00);
}

TEST_CASE("crc8 catches every single-byte corruption of a command") {
    std::string line = "M 10 -20.5 30 40 50";
    uint8_t good = crc8(line.data(), (uint8_t)line.size());
    for (size_t i = 0; i < line.size(); i++) {
        for (int v = 0; v < 256; v++) {
            if ((char)v == line[i]) continue;
            std::string bad = line;
            bad[i] = (char)v;
            CHECK(crc8(bad.data(), (uint8_t)bad.size()) != good);
        }
    }
}

static bool parse(const char* s, int32_t* v) { return parse_deci(s, (uint8_t)strlen(s), v); }

TEST_CASE("parse_deci accepts decimal numbers with at most one decimal place") {
    int32_t v = 0;
    CHECK((parse("90", &v) && v == 900));
    CHECK((parse("-12.5", &v) && v == -125));
    CHECK((parse("+0.1", &v) && v == 1));
    CHECK((parse("0", &v) && v == 0));
    CHECK((parse("-0", &v) && v == 0));
    CHECK((parse("007.0", &v) && v == 70));
    CHECK((parse("9999999.9", &v) && v == 99999999));
}

TEST_CASE("parse_deci refuses junk") {
    int32_t v = 123;
    const char* bad[] = {"", "-", "+", "1.25", "1.", ".5", "1a", "a1", "1..2", "--1", "1e3",
                         "12345678", "1 2", "0x10", "1.-"};
    for (const char* s : bad) {
        INFO("token: ", s);
        CHECK_FALSE(parse(s, &v));
    }
    CHECK(v == 123);
}

static std::string fmt(int32_t v) {
    char buf[16];
    uint8_t n = format_deci(v, buf);
    return std::string(buf, n);
}

TEST_CASE("format_deci omits a trailing .0") {
    CHECK(fmt(0) == "0");
    CHECK(fmt(900) == "90");
    CHECK(fmt(105) == "10.5");
    CHECK(fmt(-5) == "-0.5");
    CHECK(fmt(-200) == "-20");
    CHECK(fmt(2147483647) == "214748364.7");
    CHECK(fmt(-2147483647 - 1) == "-214748364.8");
}

TEST_CASE("format and parse round-trip") {
    for (int32_t v = -20000; v <= 20000; v += 7) {
        char buf[16];
        uint8_t n = format_deci(v, buf);
        int32_t back = 0;
        REQUIRE(parse_deci(buf, n, &back));
        CHECK(back == v);
    }
}

struct Capture : Output {
    std::string text;
    void write(uint8_t b) override { text.push_back((char)b); }
};

TEST_CASE("report lines carry the CRC of everything before the star") {
    Capture c;
    c.begin_report();
    c.put("<Idle|N:");
    c.put_uint(17);
    c.put_char('>');
    c.end_report();
    std::string body = "<Idle|N:17>";
    char hh[3];
    std::snprintf(hh, sizeof hh, "%02X", crc8(body.data(), (uint8_t)body.size()));
    CHECK(c.text == body + "*" + hh + "\n");
}
