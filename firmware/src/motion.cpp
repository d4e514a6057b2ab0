#include "motion.h"

namespace {
int32_t iabs(int32_t v) { return v < 0 ? -v : v; }
int32_t imin(int32_t a, int32_t b) { return a < b ? a : b; }
// Speeds are kept as mdeg per 1.024 s so the per-millisecond step is a shift, not a division.
int32_t to_q10(int32_t mdps) { return (mdps * 128 + 124) / 125; }
}  // namespace

void Motion::set_all(const int32_t* mdeg) {
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        pos_[i] = target_[i] = mdeg[i];
        frac_[i] = 0;
    }
}

void Motion::halt(uint8_t mask) {
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (!(mask & (1 << i))) continue;
        target_[i] = pos_[i];
        frac_[i] = 0;
    }
}

void Motion::move_each(const int32_t* target, uint8_t mask, int32_t v_mdps) {
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (!(mask & (1 << i))) continue;
        target_[i] = target[i];
        speed_[i] = to_q10(imin(v_mdps, vmax_mdps(i)));
    }
}

void Motion::move_sync(const int32_t* target, uint8_t mask, int32_t v_mdps) {
    // Duration: the slowest channel at min(v, its vmax). Travel <= 360000 mdeg, so
    // travel * 1000 stays inside int32.
    int32_t dur_ms = 0;
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (!(mask & (1 << i))) continue;
        int32_t v = imin(v_mdps, vmax_mdps(i));
        int32_t t = (iabs(target[i] - pos_[i]) * 1000 + v - 1) / v;
        if (t > dur_ms) dur_ms = t;
    }
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (!(mask & (1 << i))) continue;
        int32_t travel = iabs(target[i] - pos_[i]);
        target_[i] = target[i];
        frac_[i] = 0;
        int32_t v = dur_ms ? (travel * 1000 + dur_ms - 1) / dur_ms : 1;
        speed_[i] = to_q10(v < 1 ? 1 : v);
    }
}

void Motion::update(uint32_t dt_ms) {
    if (dt_ms > 1000) dt_ms = 1000;  // a stalled loop never makes a jump bigger than 1 s of motion
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        int32_t d = target_[i] - pos_[i];
        if (d == 0) {
            frac_[i] = 0;
            continue;
        }
        int32_t acc = speed_[i] * (int32_t)dt_ms + frac_[i];
        int32_t step = acc >> 10;
        frac_[i] = acc & 1023;
        if (iabs(d) <= step) {
            pos_[i] = target_[i];
            frac_[i] = 0;
        } else {
            pos_[i] += d > 0 ? step : -step;
        }
    }
}

bool Motion::moving() const {
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (pos_[i] != target_[i]) return true;
    }
    return false;
}

uint16_t pulse_ticks(uint8_t ch, int32_t q_mdeg, int16_t trim_us) {
    // AVR-friendly: one 32-bit multiply and shifts, no division. The angle from the servo centre
    // in 4-milli-degree steps (|d| <= 90000 for 360 degrees) times TICKS_Q16 (<= 21000 for
    // 40 us/deg) stays below 2^31.
    int32_t d4 = (q_mdeg - (int32_t)rc::CENTER_CD[ch] * 10) / 4;
    int32_t ticks = (d4 * (int32_t)rc::TICKS_Q16[ch] + 32768) >> 16;
    ticks = rc::SENSE[ch] * ticks + 3000 + 2 * (int32_t)trim_us;
    int32_t lo = 2 * (int32_t)rc::MIN_US[ch], hi = 2 * (int32_t)rc::MAX_US[ch];
    if (ticks < lo) ticks = lo;
    if (ticks > hi) ticks = hi;
    return (uint16_t)ticks;
}
