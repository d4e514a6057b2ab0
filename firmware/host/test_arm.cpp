#include <doctest/doctest.h>

#include <string>

#include "harness.h"

static std::string status_of(Harness& h) {
    std::string s = h.status();
    REQUIRE(s.size() > 5);
    REQUIRE(s.back() == '\n');
    size_t star = s.rfind('*');
    REQUIRE(star != std::string::npos);
    CHECK(with_crc(s.substr(0, star)) + "\n" == s);  // the report's own CRC is right
    return s.substr(0, star);
}

static std::string state_of(Harness& h) {
    std::string s = status_of(h);
    return s.substr(1, s.find('|') - 1);
}

TEST_CASE("banner at boot carries a valid CRC") {
    StringOut out;
    ArrayStorage ee;
    Arm arm(out, ee);
    arm.begin(0);
    CHECK(out.text == with_crc("[ARMPENDANT 1 firmware 0.1.0|RST:unknown]") + "\n");
}

TEST_CASE("the banner says why the board started, after boot and after Ctrl-X") {
    const char* words[] = {"unknown", "power-on", "reset-pin", "watchdog", "brown-out"};
    for (uint8_t c = RST_UNKNOWN; c <= RST_BROWN_OUT; c++) {
        StringOut out;
        ArrayStorage ee;
        Arm arm(out, ee);
        arm.begin(0, (ResetCause)c);
        std::string b = with_crc(std::string("[ARMPENDANT 1 firmware 0.1.0|RST:") + words[c] + "]");
        CHECK(out.take() == b + "\n");
        arm.feed((const uint8_t*)"\x18", 1, 0);
        CHECK(out.take() == b + "\n");
    }
}

TEST_CASE("reset cause from the MCUSR flags") {
    CHECK(reset_cause_from_flags(0x00) == RST_UNKNOWN);
    CHECK(reset_cause_from_flags(0x01) == RST_POWER_ON);
    CHECK(reset_cause_from_flags(0x05) == RST_POWER_ON);  // BORF with PORF: a power-on
    CHECK(reset_cause_from_flags(0x02) == RST_PIN);
    CHECK(reset_cause_from_flags(0x04) == RST_BROWN_OUT);
    CHECK(reset_cause_from_flags(0x08) == RST_WATCHDOG);
    CHECK(reset_cause_from_flags(0x0A) == RST_WATCHDOG);
}

TEST_CASE("boot state is Limp: no pulses, M J G refused with error:8") {
    Harness h;
    CHECK(state_of(h) == "Limp");
    CHECK_FALSE(h.arm.powered());
    CHECK(h.send("M 0 0 0 0 0") == "error:8\n");
    CHECK(h.send("J 0 0 0 0 0") == "error:8\n");
    CHECK(h.send("G 10") == "error:8\n");
    CHECK(h.send("F 20") == "ok\n");
    CHECK(h.raw("H\n") == "ok\n");
}

TEST_CASE("P sets current and target and starts pulses") {
    Harness h;
    CHECK(h.send("P 10 -20.5 30 40 -50 60") == "ok\n");
    CHECK(h.arm.powered());
    CHECK(status_of(h) ==
          "<Idle|A:10,-20.5,30,40,-50,60|T:10,-20.5,30,40,-50,60|N:0>");
    CHECK(h.arm.pulse_ticks(0) == 3000 + 222);
}

TEST_CASE("status sequence number counts up by one per report") {
    Harness h;
    for (int i = 0; i < 3; i++) {
        std::string s = status_of(h);
        CHECK(s.substr(s.find("|N:")) == "|N:" + std::to_string(i) + ">");
    }
}

TEST_CASE("$I info lines and ok") {
    Harness h;
    std::string r = h.raw("$I\n");
    std::string expect = with_crc("[INFO|FW:armpendant-uno|V:0.1.0|P:1|CH:6|RX:63|DM:500|EE:0]") +
                         "\n" + with_crc("[CH:1|MIN:-90|MAX:90|VMAX:90|HOME:0]") + "\n";
    CHECK(r.substr(0, expect.size()) == expect);
    CHECK(r.find(with_crc("[CH:6|MIN:0|MAX:90|VMAX:180|HOME:45]") + "\nok\n") != std::string::npos);
}

TEST_CASE("M moves all channels to arrive together and ends in Idle") {
    Harness h;
    h.power();
    CHECK(h.send("M 30 -15 0 0 0 F30") == "ok\n");
    CHECK(state_of(h) == "Move");
    h.advance(500);
    std::string s = status_of(h);
    CHECK(s.find("|A:15,-7.5,0,0,0,45|") != std::string::npos);
    h.advance(510);
    CHECK(status_of(h).substr(0, 40) == "<Idle|A:30,-15,0,0,0,45|T:30,-15,0,0,0,4");
}

TEST_CASE("M uses the sticky speed F when it has no F of its own") {
    Harness h;
    h.power();
    CHECK(h.send("F 10") == "ok\n");
    CHECK(h.send("M 10 0 0 0 0 45") == "ok\n");
    h.advance(500);
    CHECK(status_of(h).find("|A:5,0,") != std::string::npos);
}

TEST_CASE("a line with any value out of limits is refused whole") {
    Harness h;
    h.power();
    CHECK(h.send("M 10 10 10 10 91") == "error:4 ch5\n");
    CHECK(h.send("M 10 10 10 10 10 91") == "error:4 ch6\n");
    CHECK(h.send("J -91 0 0 0 0") == "error:4 ch1\n");
    CHECK(h.send("G -0.1") == "error:4 ch6\n");
    CHECK(h.send("P 0 61 0 0 0 0") == "error:4 ch2\n");
    h.advance(100);
    CHECK(state_of(h) == "Idle");
    CHECK(status_of(h).find("|A:0,0,0,0,0,45|T:0,0,0,0,0,45|") != std::string::npos);
}

TEST_CASE("limits are inclusive") {
    Harness h;
    h.power();
    CHECK(h.send("M -90 -60 -60 -60 -90 0") == "ok\n");
    CHECK(h.send("M 90 60 90 120 90 90") == "ok\n");
}

TEST_CASE("checksum: required on moving commands, wrong ones refused everywhere") {
    Harness h;
    h.power();
    CHECK(h.raw("M 0 0 0 0 0\n") == "error:3\n");
    CHECK(h.raw("P 0 0 0 0 0 45\n") == "error:3\n");
    CHECK(h.raw("$X\n") == "error:3\n");
    CHECK(h.raw("H*00\n") == "error:3\n");
    CHECK(h.raw(with_crc("H") + "\n") == "ok\n");
    std::string good = with_crc("M 10 0 0 0 0");
    CHECK(h.raw(good.substr(0, good.size() - 2) + "zz\n") == "error:3\n");
    CHECK(h.raw(good.substr(0, good.size() - 1) + "\n") == "error:3\n");  // one hex digit
    CHECK(h.raw(good + "0\n") == "error:3\n");                           // three
    std::string flipped = good;
    flipped[2] = '2';
    CHECK(h.raw(flipped + "\n") == "error:3\n");
    h.advance(200);
    CHECK(status_of(h).find("|T:0,0,0,0,0,45|") != std::string::npos);
}

TEST_CASE("lower-case hex digits are not a valid checksum") {
    Harness h;
    std::string line;
    for (int x = 0;; x++) {  // a body whose CRC has a letter in it
        line = with_crc("F " + std::to_string(10 + x));
        if (line.find_first_of("ABCDEF", line.find('*')) != std::string::npos) break;
    }
    std::string lower = line;
    for (size_t i = lower.find('*'); i < lower.size(); i++) lower[i] = (char)tolower(lower[i]);
    CHECK(h.raw(lower + "\n") == "error:3\n");
    CHECK(h.raw(line + "\n") == "ok\n");
}

TEST_CASE("every single-byte corruption of a move is refused and moves nothing") {
    Harness h;
    h.power();
    std::string good = with_crc("M 10 -20 30 40 50");
    for (size_t i = 0; i < good.size(); i++) {
        for (int v = 32; v < 127; v++) {
            if ((char)v == good[i] || v == '!' || v == '?') continue;
            std::string bad = good;
            bad[i] = (char)v;
            std::string r = h.raw(bad + "\n");
            INFO("line: ", bad);
            CHECK(r.rfind("error:", 0) == 0);
        }
    }
    h.advance(50);
    CHECK(status_of(h).find("|T:0,0,0,0,0,45|") != std::string::npos);
}

TEST_CASE("syntax, count and unknown-command errors") {
    Harness h;
    h.power();
    CHECK(h.send("Q 1") == "error:1\n");
    CHECK(h.send("m 0 0 0 0 0") == "error:1\n");
    CHECK(h.send("$Z") == "error:1\n");
    CHECK(h.send("M 1.25 0 0 0 0") == "error:2\n");
    CHECK(h.send("M 1 0 0 x 0") == "error:2\n");
    CHECK(h.send("M 1 F20 0 0 0 0") == "error:2\n");
    CHECK(h.send("J 1 0 0 0 0 F20") == "error:2\n");
    CHECK(h.send("M 0 0 0 0") == "error:5\n");
    CHECK(h.send("M 0 0 0 0 0 0 0") == "error:5\n");
    CHECK(h.send("J 0 0 0 0 0 0") == "error:5\n");
    CHECK(h.send("P 0 0 0 0 0") == "error:5\n");
    CHECK(h.send("G") == "error:5\n");
    CHECK(h.send("G 1 2") == "error:5\n");
    CHECK(h.send("H 1") == "error:5\n");
    CHECK(h.send("M 0 0 0 0 0 0 0 0 0 0") == "error:5\n");
    CHECK(h.send("$D 100.5") == "error:2\n");
}

TEST_CASE("extra spaces are separators, a CR before the newline is ignored") {
    Harness h;
    h.power();
    CHECK(h.raw(with_crc("M  1   2 3 4 5") + "\r\n") == "ok\n");
    CHECK(h.raw("  $I \r\n").rfind("[INFO", 0) == 0);
    CHECK(h.raw("\n") == "ok\n");
    CHECK(h.raw("H\r\r\n") == "error:1\n");
}

TEST_CASE("lines over 48 bytes are refused with error:6 and discarded whole") {
    Harness h;
    h.power();
    std::string body = "M 10 10 10 10 10";
    while (with_crc(body).size() + 1 < 48) body.insert(2, " ");
    REQUIRE(with_crc(body).size() + 1 == 48);
    CHECK(h.raw(with_crc(body) + "\n") == "ok\n");
    std::string longer = body;
    longer.insert(2, " ");
    CHECK(h.raw(with_crc(longer) + "\n") == "error:6\n");
    CHECK(h.raw(std::string(200, 'A') + "\n") == "error:6\n");
    // the CR counts: 47 bytes + CR + LF is too long
    CHECK(h.raw(with_crc(body) + "\r\n") == "error:6\n");
    CHECK(h.send("H") == "ok\n");  // and the next line is fine
}

TEST_CASE("speed limits: error:9") {
    Harness h;
    h.power();
    CHECK(h.send("F 0") == "error:9\n");
    CHECK(h.send("F 0.9") == "error:9\n");
    CHECK(h.send("F 180.1") == "error:9\n");
    CHECK(h.send("F 1") == "ok\n");
    CHECK(h.send("F 180") == "ok\n");
    CHECK(h.send("F 12.5") == "ok\n");
    CHECK(h.send("M 1 0 0 0 0 F0") == "error:9\n");
    CHECK(h.send("M 1 0 0 0 0 F200") == "error:9\n");
    CHECK(h.send("G 10 F181") == "error:9\n");
    CHECK(h.send("G 10 F180") == "ok\n");
}

TEST_CASE("E-stop halts at once, latches, and only $X clears it") {
    Harness h;
    h.power();
    h.send("M 60 0 0 0 0 F60");
    h.advance(250);
    CHECK(h.raw("!") == "");
    std::string s = status_of(h);
    CHECK(s.rfind("<Stop|A:15,0,0,0,0,45|T:15,0,0,0,0,45|", 0) == 0);
    CHECK(h.arm.powered());  // servos keep holding
    CHECK(h.send("M 0 0 0 0 0") == "error:7\n");
    CHECK(h.send("J 0 0 0 0 0") == "error:7\n");
    CHECK(h.send("G 0") == "error:7\n");
    CHECK(h.send("P 0 0 0 0 0 0") == "error:7\n");
    h.raw("\x18");
    CHECK(state_of(h) == "Stop");  // Ctrl-X does not clear the latch
    CHECK(h.send("$X") == "ok\n");
    CHECK(state_of(h) == "Idle");
    CHECK(h.send("M 0 0 0 0 0") == "ok\n");
}

TEST_CASE("realtime characters act in the middle of a line") {
    Harness h;
    h.power();
    std::string line = with_crc("M 10 0 0 0 0");
    std::string r = h.raw(line.substr(0, 4) + "?" + line.substr(4) + "\n");
    CHECK(r.rfind("<Idle|", 0) == 0);
    CHECK(r.substr(r.size() - 3) == "ok\n");
    h.raw(line.substr(0, 4));
    h.raw("!");
    CHECK(h.raw(line.substr(4) + "\n") == "error:7\n");
}

TEST_CASE("E-stop in Limp latches too") {
    Harness h;
    h.raw("!");
    CHECK(state_of(h) == "Stop");
    CHECK(h.send("P 0 0 0 0 0 45") == "error:7\n");
    CHECK(h.send("$X") == "ok\n");
    CHECK(state_of(h) == "Limp");
}

TEST_CASE("Ctrl-X discards the partial line and unread input, halts and prints the banner") {
    Harness h;
    h.power();
    h.send("M 50 0 0 0 0 F50");
    h.advance(100);
    std::string r = h.raw(with_crc("M 0 0 0 0 0") + "\n" + "M 1 2\x18");
    CHECK(r == with_crc("[ARMPENDANT 1 firmware 0.1.0|RST:unknown]") + "\n");
    CHECK(h.send("H") == "ok\n");  // the half line is gone
    std::string s = status_of(h);
    CHECK(s.rfind("<Idle|A:5,0,0,0,0,45|T:5,0,0,0,0,45|", 0) == 0);
}

TEST_CASE("H halts without latching") {
    Harness h;
    h.power();
    h.send("M 50 0 0 0 0 F50");
    h.advance(200);
    CHECK(h.send("H") == "ok\n");
    CHECK(status_of(h).rfind("<Idle|A:10,0,0,0,0,45|T:10,0,0,0,0,45|", 0) == 0);
    CHECK(h.send("M 0 0 0 0 0") == "ok\n");
}

TEST_CASE("J jogs toward targets at the sticky speed and the deadman stops a silent stream") {
    Harness h;
    h.power();
    CHECK(h.send("F 20") == "ok\n");
    CHECK(h.send("J 40 0 0 0 0") == "ok\n");
    CHECK(state_of(h) == "Jog");
    h.advance(250);
    CHECK(h.send("J 40 0 0 0 0") == "ok\n");  // stream alive
    h.advance(400);
    CHECK(state_of(h) == "Jog");
    h.advance(100);  // 500 ms since the last J
    CHECK(status_of(h).rfind("<Idle|A:15,0,0,0,0,45|T:15,0,0,0,0,45|", 0) == 0);
    h.advance(500);
    CHECK(status_of(h).rfind("<Idle|A:15,", 0) == 0);
}

TEST_CASE("the deadman halts the joints but lets a gripper move finish") {
    Harness h;
    h.power();
    CHECK(h.send("F 20") == "ok\n");
    CHECK(h.send("J 40 0 0 0 0") == "ok\n");
    CHECK(h.send("G 85 F10") == "ok\n");
    CHECK(state_of(h) == "Jog");
    h.advance(500);  // deadman: joint 1 stops at 10, the gripper is at 50 on its way to 85
    CHECK(status_of(h).rfind("<Move|A:10,0,0,0,0,50|T:10,0,0,0,0,85|", 0) == 0);
    h.advance(3500);
    CHECK(status_of(h).rfind("<Idle|A:10,0,0,0,0,85|", 0) == 0);
}

TEST_CASE("$D changes the deadman time") {
    Harness h;
    h.power();
    CHECK(h.send("$D 99") == "error:10\n");
    CHECK(h.send("$D 5001") == "error:10\n");
    CHECK(h.send("$D 200") == "ok\n");
    CHECK(h.raw("$I\n").find("|DM:200|") != std::string::npos);
    h.send("J 10 0 0 0 0");
    h.advance(199);
    CHECK(state_of(h) == "Jog");
    h.advance(1);
    CHECK(state_of(h) == "Idle");
}

TEST_CASE("$R sends automatic status reports") {
    Harness h;
    CHECK(h.send("$R 19") == "error:10\n");
    CHECK(h.send("$R 5001") == "error:10\n");
    CHECK(h.send("$R 100") == "ok\n");
    h.advance(1000);
    std::string r = h.out.take();
    size_t n = 0;
    for (size_t p = r.find("<Limp"); p != std::string::npos; p = r.find("<Limp", p + 1)) n++;
    CHECK(n == 10);
    CHECK(h.send("$R 0") == "ok\n");
    h.advance(1000);
    CHECK(h.out.take() == "");
}

TEST_CASE("$T trims the pulse, is saved in EEPROM and survives a reboot") {
    Harness h;
    h.power();
    CHECK(h.send("$T 1 201") == "error:10\n");
    CHECK(h.send("$T 7 0") == "error:10\n");
    CHECK(h.send("$T 0 0") == "error:10\n");
    CHECK(h.send("$T 1 -200") == "ok\n");
    h.advance(300);  // eased in at 7/8 of the speed limit: 200 us at 0.87 us/ms
    CHECK(h.arm.pulse_ticks(0) == 3000 - 400);
    CHECK(h.send("$T 1 25") == "ok\n");
    h.advance(300);
    CHECK(h.arm.pulse_ticks(0) == 3050);
    StringOut out2;
    Arm again(out2, h.eeprom);
    again.begin(0);
    CHECK(again.eeprom_valid());
    CHECK(again.settings().trim_us[0] == 25);
    CHECK(h.raw("$S\n").find(with_crc("[SET|CH:1|MIN:-90|MAX:90|TRIM:25]")) != std::string::npos);
}

TEST_CASE("$L tightens limits within the built-in ones and they are enforced") {
    Harness h;
    h.power();
    CHECK(h.send("$L 1 -91 90") == "error:10\n");
    CHECK(h.send("$L 1 10 5") == "error:10\n");
    CHECK(h.send("$L 1 -45.5 45") == "ok\n");
    CHECK(h.send("M 46 0 0 0 0") == "error:4 ch1\n");
    CHECK(h.send("M -45.5 0 0 0 0") == "ok\n");
    CHECK(h.raw("$I\n").find("[CH:1|MIN:-45.5|MAX:45|") != std::string::npos);
    h.advance(2000);  // at rest: settings that move a servo wait for it
    CHECK(h.send("$E") == "ok\n");
    CHECK(h.send("M 90 0 0 0 0") == "ok\n");
    CHECK(h.arm.settings().trim_us[0] == 0);
}

TEST_CASE("EEPROM write failure: error:11 and nothing changes") {
    Harness h;
    h.power();
    h.eeprom.fail_at = 3;
    CHECK(h.send("$T 1 50") == "error:11\n");
    CHECK(h.arm.settings().trim_us[0] == 0);
    CHECK(h.arm.pulse_ticks(0) == 3000);
}

TEST_CASE("the info line reports EE:1 once settings are saved") {
    Harness h;
    CHECK(h.raw("$I\n").find("|EE:0]") != std::string::npos);
    CHECK(h.send("$E") == "ok\n");
    CHECK(h.raw("$I\n").find("|EE:1]") != std::string::npos);
}

TEST_CASE("G moves the gripper alone; a jog stays a jog") {
    Harness h;
    h.power();
    CHECK(h.send("G 0 F90") == "ok\n");
    CHECK(state_of(h) == "Move");
    h.advance(250);
    CHECK(status_of(h).find("|A:0,0,0,0,0,22.5|") != std::string::npos);
    h.advance(300);
    CHECK(state_of(h) == "Idle");
    h.send("J 5 0 0 0 0");
    h.send("G 10");
    CHECK(state_of(h) == "Jog");
}

TEST_CASE("M with a gripper value moves it in sync") {
    Harness h;
    h.power();
    CHECK(h.send("M 0 0 0 0 0 90 F45") == "ok\n");
    h.advance(500);
    CHECK(status_of(h).find("|A:0,0,0,0,0,67.5|") != std::string::npos);
}

TEST_CASE("a limp arm reports the home pose") {
    Harness h;
    CHECK(status_of(h) == "<Limp|A:0,0,0,0,0,45|T:0,0,0,0,0,45|N:0>");
}

TEST_CASE("a move with nothing to travel is Idle at once") {
    Harness h;
    h.power();
    CHECK(h.send("M 0 0 0 0 0") == "ok\n");
    CHECK(state_of(h) == "Idle");
    CHECK(h.send("G 45") == "ok\n");
    CHECK(state_of(h) == "Idle");
}

TEST_CASE("F during a jog changes the jog speed at once") {
    Harness h;
    h.power();
    h.send("F 10");
    h.send("J 40 0 0 0 0");
    h.advance(100);
    h.send("F 40");
    h.advance(100);
    CHECK(status_of(h).find("|A:5,0,") != std::string::npos);
}

TEST_CASE("a J during a move turns it into a jog") {
    Harness h;
    h.power();
    h.send("M 50 0 0 0 0 F50");
    h.advance(100);
    CHECK(h.send("J 0 0 0 0 0") == "ok\n");
    CHECK(state_of(h) == "Jog");
}
