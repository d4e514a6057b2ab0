// Issue 10 items 1 and 3 on the portable code: realtime bytes noted by the receive interrupt,
// and no command changing a powered servo's pulse faster than the channel's speed limit.
#include <doctest/doctest.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "harness.h"

namespace {

std::string state_line(Harness& h) {
    std::string s = h.status();
    return s.substr(0, s.rfind('*'));
}

// The most a channel's pulse may change in one 20 ms servo frame at its VMAX, in 0.5 us ticks
// (VMAX deg/s * 0.02 s * 11.111 us/deg * 2), plus one tick of rounding.
double max_ticks_per_frame(uint8_t ch) { return rc::VMAX_DD[ch] / 10.0 * 0.02 * 11.1111 * 2 + 1; }

// Advances ms milliseconds; returns the largest change of any channel's pulse over a frame
// relative to its limit (<= 1 means within the speed limit).
double worst_rate(Harness& h, uint32_t ms) {
    double worst = 0;
    uint16_t prev[RC_CHANNELS];
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) prev[ch] = h.arm.pulse_ticks(ch);
    for (uint32_t t = 0; t < ms; t += 20) {
        h.advance(20);
        for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
            uint16_t now = h.arm.pulse_ticks(ch);
            double r = std::abs((int)now - (int)prev[ch]) / max_ticks_per_frame(ch);
            if (r > worst) worst = r;
            prev[ch] = now;
        }
    }
    return worst;
}

}  // namespace

TEST_CASE("a noted E-stop holds the pose before the next motion step and refuses waiting lines") {
    Harness h;
    h.power();
    h.send("M 60 0 0 0 0 F30");
    h.advance(200);
    uint16_t at = h.arm.pulse_ticks(0);
    h.arm.realtime('!');  // the receive interrupt: nothing else happens in it
    CHECK(h.arm.realtime_pending());
    CHECK(h.out.take() == "");
    h.advance(100);  // the loop comes round late: the tick applies it before moving
    CHECK(h.arm.pulse_ticks(0) == at);
    CHECK(h.arm.state() == ST_STOP);
    h.arm.realtime('!');
    CHECK(h.send("$X") == "ok\n");  // a later $X: the E-stop noted before it comes first
    CHECK(h.arm.state() == ST_IDLE);
    h.arm.realtime('!');
    CHECK(h.send("M 0 0 0 0 0") == "error:7\n");  // a line that waited behind the byte
}

TEST_CASE("service() acts on noted Ctrl-X, E-stop and status, once each") {
    Harness h;
    h.power();
    h.send("M 60 0 0 0 0 F30");
    h.advance(100);
    h.arm.realtime('?');
    h.arm.realtime('?');  // coalesced: one report for the queries noted before the loop ran
    h.arm.realtime(0x18);
    CHECK(h.arm.reset_pending());
    h.arm.service(h.now);
    std::string out = h.out.take();
    CHECK(out.rfind(with_crc("[ARMPENDANT 1 firmware 0.1.0|RST:unknown]") + "\n", 0) == 0);
    CHECK(out.find("<Idle|A:3,0,0,0,0,45|T:3,0,0,0,0,45|") != std::string::npos);
    CHECK_FALSE(h.arm.realtime_pending());
    h.arm.service(h.now);
    CHECK(h.out.take() == "");
}

TEST_CASE("P while powered moves there at the sticky speed instead of jumping") {
    Harness h;
    h.power("P 0 0 0 0 0 45");
    CHECK(h.send("P 70 -40 60 90 -80 90") == "ok\n");
    CHECK(state_line(h).rfind("<Move|A:0,0,0,0,0,45|T:70,-40,60,90,-80,90|", 0) == 0);
    CHECK(worst_rate(h, 1000) <= 1.0);
    h.advance(2000);  // 90 deg of the longest travel at 30 deg/s: 3 s in all
    CHECK(state_line(h).rfind("<Idle|A:70,-40,60,90,-80,90|T:70,-40,60,90,-80,90|", 0) == 0);
    CHECK(h.send("F 180") == "ok\n");
    CHECK(h.send("P -90 60 -60 -60 90 0") == "ok\n");  // fast: still each channel's VMAX
    CHECK(worst_rate(h, 2500) <= 1.0);
    CHECK(state_line(h).rfind("<Idle|A:-90,60,-60,-60,90,0|", 0) == 0);
}

TEST_CASE("a trim change eases the pulse at the speed limit, only while nothing else moves") {
    Harness h;
    h.power();
    CHECK(h.send("$T 1 200") == "ok\n");
    CHECK(h.arm.pulse_ticks(0) == 3000);  // not at once
    CHECK(h.arm.trims_easing());
    CHECK(h.send("$T 6 -200") == "error:12\n");  // a trim still easing is motion
    CHECK(worst_rate(h, 100) <= 1.0);
    CHECK(h.arm.pulse_ticks(0) > 3100);  // 7/8 us/ms on channel 1 (7/8 of 90 deg/s)
    h.advance(200);
    CHECK_FALSE(h.arm.trims_easing());
    CHECK(h.arm.pulse_ticks(0) == 3400);
    CHECK(h.send("$T 6 -200") == "ok\n");
    h.advance(300);
    CHECK(h.arm.pulse_ticks(5) == 2600);
    // a move that starts while a trim eases pauses the easing until it ends: the trim never
    // adds to a motion, and the move never waits
    CHECK(h.send("$T 1 -200") == "ok\n");
    h.advance(100);
    int16_t trim_at = h.arm.trim_now(0);
    CHECK(trim_at < 200);
    CHECK(trim_at > -200);
    CHECK(h.send("M 60 0 0 0 0 F90") == "ok\n");
    CHECK(worst_rate(h, 600) <= 1.0);
    CHECK(h.arm.trim_now(0) == trim_at);  // held for the whole move
    CHECK(h.arm.state() == ST_MOVE);
    CHECK(h.send("$T 1 0") == "error:12\n");  // and refused while it moves
    CHECK(worst_rate(h, 800) <= 1.0);           // the move ends, then the rest eases in
    CHECK(h.arm.state() == ST_IDLE);
    CHECK_FALSE(h.arm.trims_easing());
    CHECK(h.arm.pulse_ticks(0) == 3000 + 1333 - 400);
    CHECK(h.send("$E") == "ok\n");  // defaults: eased back too
    CHECK(worst_rate(h, 300) <= 1.0);
    CHECK(h.arm.pulse_ticks(0) == 3000 + 1333);
}

TEST_CASE("a trim change reaches the servo at no more than 2 deg per 20 ms frame, gripper too") {
    // the gripper: VMAX 180 deg/s, 7/8 of it would be 3.1 deg per frame; channel 1: 90 deg/s
    const uint8_t chs[2] = {5, 0};
    const char* lines[2] = {"$T 6 -200", "$T 1 200"};
    for (int k = 0; k < 2; k++) {
        CAPTURE(k);
        Harness h;
        h.power();
        CHECK(h.send(lines[k]) == "ok\n");
        int32_t worst = 0;
        for (int frame = 0; frame < 30; frame++) {
            int32_t before = h.arm.pulse_ticks(chs[k]);
            h.advance(20);
            int32_t d = h.arm.pulse_ticks(chs[k]) - before;
            if (d < 0) d = -d;
            if (d > worst) worst = d;
        }
        CHECK_FALSE(h.arm.trims_easing());
        CHECK(worst <= 2 * 2 * 11111 / 1000);  // ticks of 0.5 us: 2 deg = 22.2 us = 44 ticks
        CHECK(worst > 30);                      // eased close to the cap, not crawling
    }
}

TEST_CASE("an E-stop ends a trim easing where it is: saved so, nothing eases in after $X") {
    Harness h;
    CHECK(h.send("$T 2 100") == "ok\n");
    CHECK(h.arm.trim_now(1) == 100);  // limp: nothing pulses, nothing to ease
    h.power();
    CHECK(h.arm.pulse_ticks(1) == 3200);  // the first pulse has the saved trim
    CHECK(h.send("$T 2 -100") == "ok\n");
    h.advance(60);
    h.raw("!");
    uint16_t held = h.arm.pulse_ticks(1);
    CHECK(held < 3200);
    CHECK(held > 2800);
    CHECK_FALSE(h.arm.trims_easing());
    int16_t reached = h.arm.trim_now(1);
    CHECK(h.arm.settings().trim_us[1] == reached);  // the trim is what the servo got
    CHECK(h.raw("$S\n").find("|TRIM:" + std::to_string(reached) + "]") != std::string::npos);
    h.advance(500);
    CHECK(h.arm.pulse_ticks(1) == held);
    CHECK(h.send("$X") == "ok\n");
    h.advance(500);
    CHECK(h.arm.pulse_ticks(1) == held);  // nothing queued behind the latch
    StringOut out2;
    Arm again(out2, h.eeprom);  // and the EEPROM says the same
    again.begin(0);
    CHECK(again.settings().trim_us[1] == reached);
}

namespace {

// Everything a refused setting could have changed: the pulses, the settings, the EEPROM.
struct Snapshot {
    uint16_t pulses[RC_CHANNELS];
    Settings settings;
    std::vector<uint8_t> eeprom;
    explicit Snapshot(Harness& h) : settings(h.arm.settings()), eeprom(h.eeprom.bytes) {
        for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) pulses[ch] = h.arm.pulse_ticks(ch);
    }
    bool same_settings(Harness& h) const {
        const Settings& now = h.arm.settings();
        for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
            if (now.trim_us[ch] != settings.trim_us[ch] || now.min_dd[ch] != settings.min_dd[ch] ||
                now.max_dd[ch] != settings.max_dd[ch]) {
                return false;
            }
        }
        return h.eeprom.bytes == eeprom;
    }
};

const char* const SERVO_SETTINGS[] = {"$T 2 150", "$L 1 -45 45", "$E"};

}  // namespace

TEST_CASE("$T, $L and $E are refused while latched (error:7): nothing changes, then or at $X") {
    Harness h;
    h.power();
    CHECK(h.send("$T 3 40") == "ok\n");  // something for $E to undo
    h.advance(200);
    h.raw("!");
    Snapshot before(h);
    for (const char* line : SERVO_SETTINGS) {
        CAPTURE(line);
        CHECK(h.send(line) == "error:7\n");
        CHECK(before.same_settings(h));
    }
    // settings that move nothing still answer while latched
    CHECK(h.send("F 20") == "ok\n");
    CHECK(h.send("$D 800") == "ok\n");
    CHECK(h.raw("$S\n").find("ok\n") != std::string::npos);
    h.advance(300);
    CHECK(h.send("$X") == "ok\n");
    h.advance(500);
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) CHECK(h.arm.pulse_ticks(ch) == before.pulses[ch]);
    CHECK(h.send("$T 2 150") == "ok\n");  // at rest after $X: accepted and eased in
    h.advance(300);
    CHECK(h.arm.trim_now(1) == 150);
}

TEST_CASE("$T, $L and $E are refused while anything moves (error:12), whatever moves") {
    struct Case {
        const char* what;
        const char* start;  // the line that starts the motion
    };
    const Case cases[] = {
        {"a move of the base", "M 60 0 0 0 0"},
        {"a jog", "J 10 0 0 0 0"},
        {"the gripper", "G 0"},
        {"a power-up pose while powered", "P 20 0 0 0 0 45"},
        {"a trim easing", "$T 1 200"},
    };
    for (const Case& c : cases) {
        CAPTURE(c.what);
        Harness h;
        h.power();
        CHECK(h.send(c.start) == "ok\n");
        h.advance(40);
        for (const char* line : SERVO_SETTINGS) {
            CAPTURE(line);
            Snapshot before(h);
            CHECK(h.send(line) == "error:12\n");
            CHECK(before.same_settings(h));
            CHECK(h.arm.trim_now(1) == 0);  // the shoulder's trim never started to ease
        }
        CHECK(h.send("F 20") == "ok\n");  // the speed is not a setting that moves a servo
        CHECK(h.send("H") == "ok\n");
        h.advance(400);
        CHECK(h.arm.state() == ST_IDLE);
        CHECK(h.send("$T 2 150") == "ok\n");  // at rest: accepted and eased in
        h.advance(300);
        CHECK(h.arm.trim_now(1) == 150);
        CHECK(h.send("$L 1 -45 45") == "ok\n");
        CHECK(h.send("$E") == "ok\n");
    }
}

TEST_CASE("a jog stream holding still moves nothing: a trim is taken, a moving J pauses it") {
    // the host streams every move as J setpoints; the arm stays Jog until the deadman
    Harness h;
    h.power();
    CHECK(h.send("J 0 0 0 0 0") == "ok\n");  // at the target already
    CHECK(h.arm.state() == ST_JOG);
    CHECK(h.send("$T 2 150") == "ok\n");
    h.advance(50);
    CHECK(h.send("J 20 0 0 0 0") == "ok\n");  // the jog moves again
    int16_t at = h.arm.trim_now(1);
    CHECK(at > 0);
    CHECK(at < 150);
    CHECK(h.send("$T 3 10") == "error:12\n");
    CHECK(worst_rate(h, 400) <= 1.0);
    CHECK(h.arm.state() == ST_JOG);
    CHECK(h.arm.trim_now(1) == at);  // paused while the base moves
    h.advance(400);                  // the deadman halts the jog: at rest, the rest eases in
    CHECK(h.arm.state() == ST_IDLE);
    CHECK(h.arm.trim_now(1) == 150);
}

TEST_CASE("a limp arm takes $T, $L and $E at once: nothing pulses") {
    Harness h;
    for (const char* line : SERVO_SETTINGS) CHECK(h.send(line) == "ok\n");
    CHECK(h.send("$T 2 150") == "ok\n");
    CHECK(h.arm.trim_now(1) == 150);
}
