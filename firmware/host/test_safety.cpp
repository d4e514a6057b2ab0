// Issue 10 items 1 and 3 on the portable code: realtime bytes noted by the receive interrupt,
// and no command changing a powered servo's pulse faster than the channel's speed limit.
#include <doctest/doctest.h>

#include <cstdlib>
#include <string>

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

TEST_CASE("a trim change eases the pulse at the speed limit, and waits for a channel at VMAX") {
    Harness h;
    h.power();
    CHECK(h.send("$T 1 200") == "ok\n");
    CHECK(h.send("$T 6 -200") == "ok\n");
    CHECK(h.arm.pulse_ticks(0) == 3000);  // not at once
    CHECK(h.arm.trims_easing());
    CHECK(worst_rate(h, 100) <= 1.0);
    CHECK(h.arm.pulse_ticks(0) > 3100);  // 7/8 us/ms on channel 1 (7/8 of 90 deg/s)
    h.advance(200);
    CHECK_FALSE(h.arm.trims_easing());
    CHECK(h.arm.pulse_ticks(0) == 3400);
    CHECK(h.arm.pulse_ticks(5) == 2600);
    // a move at VMAX leaves nothing of the speed limit for easing: the sum stays within it
    CHECK(h.send("M 60 0 0 0 0 F90") == "ok\n");
    CHECK(h.send("$T 1 -200") == "ok\n");
    CHECK(worst_rate(h, 700) <= 1.0);
    CHECK(h.arm.trims_easing());  // still 400 us to go when the move ends
    CHECK(worst_rate(h, 500) <= 1.0);
    CHECK_FALSE(h.arm.trims_easing());
    CHECK(h.arm.pulse_ticks(0) == 3000 + 1333 - 400);
    CHECK(h.send("$E") == "ok\n");  // defaults: eased back too
    CHECK(worst_rate(h, 300) <= 1.0);
    CHECK(h.arm.pulse_ticks(0) == 3000 + 1333);
}

TEST_CASE("a trim change reaches the servo at no more than 2 deg per 20 ms frame, gripper too") {
    Harness h;
    h.power();
    CHECK(h.send("$T 6 -200") == "ok\n");  // the gripper: VMAX 180 deg/s, 7/8 of it is 3.1/frame
    CHECK(h.send("$T 1 200") == "ok\n");
    int32_t worst[2] = {0, 0};
    const uint8_t chs[2] = {5, 0};
    for (int frame = 0; frame < 30; frame++) {
        int32_t before[2] = {h.arm.pulse_ticks(chs[0]), h.arm.pulse_ticks(chs[1])};
        h.advance(20);
        for (int k = 0; k < 2; k++) {
            int32_t d = h.arm.pulse_ticks(chs[k]) - before[k];
            if (d < 0) d = -d;
            if (d > worst[k]) worst[k] = d;
        }
    }
    CHECK_FALSE(h.arm.trims_easing());
    CHECK(h.arm.trim_now(5) == -200);
    CHECK(worst[0] <= 2 * 2 * 11111 / 1000);  // ticks of 0.5 us: 2 deg = 22.2 us = 44 ticks
    CHECK(worst[1] <= 2 * 2 * 11111 / 1000);
    CHECK(worst[0] > 30);  // eased close to the cap, not crawling
}

TEST_CASE("an E-stop freezes a trim easing until $X; a limp arm takes the trim at once") {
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
    h.advance(500);
    CHECK(h.arm.pulse_ticks(1) == held);
    CHECK(h.send("$X") == "ok\n");
    h.advance(500);
    CHECK(h.arm.pulse_ticks(1) == 2800);
}
