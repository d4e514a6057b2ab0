// Non-blocking motion of the six channels in fixed point: positions in milli-degrees, speeds in
// milli-degrees per second, advanced by elapsed milliseconds. No accelerations: every channel
// moves at constant speed toward its target and stops on it.
#ifndef ARMPENDANT_MOTION_H
#define ARMPENDANT_MOTION_H

#include <stdint.h>

#include "robot_config.h"

class Motion {
public:
    void set_all(const int32_t* mdeg);  // current = target = mdeg (power-up pose)
    void halt(uint8_t mask = 0x3F);     // targets = current for the channels in mask
    // Synchronised move of the channels in mask (bit i = channel i): all arrive together,
    // the longest travel at v_mdps, none faster than its own vmax.
    void move_sync(const int32_t* target, uint8_t mask, int32_t v_mdps);
    // Each channel in mask heads for its target at min(v, its vmax), independently.
    void move_each(const int32_t* target, uint8_t mask, int32_t v_mdps);
    void update(uint32_t dt_ms);
    bool moving() const;
    int32_t pos(uint8_t ch) const { return pos_[ch]; }
    int32_t target(uint8_t ch) const { return target_[ch]; }
    int32_t speed(uint8_t ch) const { return speed_[ch] * 125 / 128; }  // mdeg/s

    static int32_t vmax_mdps(uint8_t ch) { return (int32_t)rc::VMAX_DD[ch] * 100; }

private:
    int32_t pos_[RC_CHANNELS] = {0};
    int32_t target_[RC_CHANNELS] = {0};
    int32_t speed_[RC_CHANNELS] = {0};  // mdeg per 1024 ms
    int32_t frac_[RC_CHANNELS] = {0};   // carried sub-milli-degree motion, 1/1024 mdeg
};

// Pulse width for channel ch at joint angle q (milli-degrees) plus a trim, in half-microsecond
// ticks (the Timer1 resolution): 1500 + sense*(q - center)*us_per_deg + trim, clamped to the
// servo's [min_us, max_us].
uint16_t pulse_ticks(uint8_t ch, int32_t q_mdeg, int16_t trim_us);

#endif
