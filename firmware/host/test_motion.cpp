#include <doctest/doctest.h>

#include <cstdlib>

#include "motion.h"

static Motion at(const int32_t* mdeg) {
    Motion m;
    m.set_all(mdeg);
    return m;
}

TEST_CASE("move_sync: every channel arrives together, the longest at the commanded speed") {
    const int32_t start[6] = {0, 0, 0, 0, 0, 45000};
    Motion m = at(start);
    const int32_t target[6] = {30000, -15000, 6000, 0, 0, 45000};
    m.move_sync(target, 0x1F, 30000);  // 30 deg/s: 1 s for the 30 degree base travel
    m.update(500);
    CHECK(std::abs(m.pos(0) - 15000) <= 30);
    CHECK(std::abs(m.pos(1) + 7500) <= 30);
    CHECK(std::abs(m.pos(2) - 3000) <= 30);
    CHECK(m.moving());
    m.update(499);
    CHECK(m.moving());
    m.update(2);
    CHECK_FALSE(m.moving());
    for (int i = 0; i < 6; i++) CHECK(m.pos(i) == target[i]);
}

TEST_CASE("move_sync never drives a channel above its own max speed") {
    const int32_t start[6] = {0, 0, 0, 0, 0, 0};
    Motion m = at(start);
    const int32_t target[6] = {90000, 0, 0, 0, 0, 90000};  // base vmax 90, gripper 180 deg/s
    m.move_sync(target, 0x3F, 180000);
    CHECK(m.speed(0) <= 90000);
    CHECK(m.speed(5) <= 90000);  // held back so both arrive together
    int steps = 0;
    while (m.moving() && steps < 5000) {
        m.update(1);
        steps++;
    }
    CHECK(steps >= 999);
    CHECK(steps <= 1001);
}

TEST_CASE("move_each: channels head for their targets independently, capped at vmax") {
    const int32_t start[6] = {0, 0, 0, 0, 0, 0};
    Motion m = at(start);
    const int32_t target[6] = {10000, -1000, 0, 0, 0, 0};
    m.move_each(target, 0x1F, 200000);
    CHECK(m.speed(0) == 90000);
    m.update(100);
    CHECK(m.pos(0) == 9000);
    CHECK(m.pos(1) == -1000);  // short travel reached and held
}

TEST_CASE("slow speeds accumulate sub-step motion over 1 ms updates") {
    const int32_t start[6] = {0, 0, 0, 0, 0, 0};
    Motion m = at(start);
    const int32_t target[6] = {1000, 0, 0, 0, 0, 0};
    m.move_each(target, 0x01, 1000);  // 1 deg/s = 1 mdeg per ms
    for (int i = 0; i < 250; i++) m.update(1);
    CHECK(m.pos(0) == 250);
    m.move_each(target, 0x01, 300);  // 0.3 mdeg per ms
    for (int i = 0; i < 1000; i++) m.update(1);
    CHECK(m.pos(0) == 550);
}

TEST_CASE("halt freezes targets at the current position") {
    const int32_t start[6] = {0, 0, 0, 0, 0, 0};
    Motion m = at(start);
    const int32_t target[6] = {50000, 0, 0, 0, 0, 0};
    m.move_each(target, 0x01, 10000);
    m.update(100);
    m.halt();
    CHECK_FALSE(m.moving());
    CHECK(m.target(0) == m.pos(0));
    m.update(1000);
    CHECK(m.pos(0) == 1000);
}

TEST_CASE("a stalled loop moves at most one second's worth") {
    const int32_t start[6] = {0, 0, 0, 0, 0, 0};
    Motion m = at(start);
    const int32_t target[6] = {60000, 0, 0, 0, 0, 0};
    m.move_each(target, 0x01, 10000);
    m.update(100000);
    CHECK(m.pos(0) == 10000);
}

TEST_CASE("pulse_ticks follows the robot file mapping") {
    // 1500 us at the servo centre, 11.111 us per degree, in 0.5 us ticks.
    CHECK(pulse_ticks(0, 0, 0) == 3000);
    CHECK(pulse_ticks(0, 90000, 0) == 3000 + 2000);   // 1500 + 90*11.111 = 2500 us
    CHECK(pulse_ticks(0, -90000, 0) == 3000 - 2000);  // 500 us
    CHECK(pulse_ticks(0, 45000, 0) == 4000);          // 2000 us
    CHECK(pulse_ticks(2, 15000, 0) == 3000);          // elbow centre is q = 15
    CHECK(pulse_ticks(3, 30000, 0) == 3000);          // wrist roll centre is q = 30
    CHECK(pulse_ticks(5, 45000, 0) == 3000);          // gripper centre 45
    CHECK(pulse_ticks(0, 12300, 0) == 3273);          // 1636.67 us
    CHECK(pulse_ticks(0, -12300, 0) == 2727);
}

TEST_CASE("pulse_ticks adds the trim and clamps to the servo range") {
    CHECK(pulse_ticks(0, 0, 100) == 3200);
    CHECK(pulse_ticks(0, 0, -200) == 2600);
    CHECK(pulse_ticks(0, 90000, 200) == 5000);   // clamped to 2500 us
    CHECK(pulse_ticks(3, 120000, 0) == 5000);    // 1500 + 90*11.111
    CHECK(pulse_ticks(3, -60000, -50) == 1000);  // clamped to 500 us
}
