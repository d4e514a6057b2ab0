// The arm side of docs/protocol.md: line assembly, realtime characters, command execution,
// replies, status reports, deadman and EEPROM settings. Plain C++ (no Arduino headers) so the
// host unit tests run the very code the UNO runs; the AVR main loop feeds it UART bytes and
// millis() and copies pulse_ticks() into the Timer1 pulse generator.
#ifndef ARMPENDANT_ARM_H
#define ARMPENDANT_ARM_H

#include <stdint.h>

#include "motion.h"
#include "settings.h"
#include "textio.h"

enum ArmState : uint8_t { ST_LIMP, ST_IDLE, ST_MOVE, ST_JOG, ST_STOP, ST_FAULT };

namespace arm_limits {
const uint8_t LINE_MAX = 48;        // bytes per line including the newline
const uint8_t RX_WINDOW = 63;       // advertised receive window (the UART ring)
const uint16_t DEADMAN_DEFAULT = 500;
const int32_t SPEED_DEFAULT_DD = 300;  // sticky speed at boot: 30 deg/s
}  // namespace arm_limits

#ifdef ARM_TEST_HOOKS
// Test builds only (`make TEST_HOOKS=1`, never the shipped firmware): `$W` answers ok and then
// calls this, which never returns and never feeds the watchdog (defined by the AVR main).
[[noreturn]] void arm_test_hang();
#endif

class Arm {
public:
    Arm(Output& out, Storage& storage) : out_(out), storage_(storage) {}

    void begin(uint32_t now_ms);  // load EEPROM settings, print the banner; state Limp
    void feed(const uint8_t* data, uint8_t n, uint32_t now_ms);  // received UART bytes
    void tick(uint32_t now_ms);  // advance motion, deadman, automatic status

    ArmState state() const;
    bool powered() const { return powered_; }
    uint16_t pulse_ticks(uint8_t ch) const {
        return ::pulse_ticks(ch, motion_.pos(ch), settings_.trim_us[ch]);
    }
    const Motion& motion() const { return motion_; }
    const Settings& settings() const { return settings_; }
    bool eeprom_valid() const { return ee_valid_; }
    int32_t speed_mdps() const { return speed_mdps_; }
    uint16_t deadman_ms() const { return deadman_ms_; }

private:
    enum Mode : uint8_t { MODE_IDLE, MODE_MOVE, MODE_JOG };
    struct Cmd;

    void line_byte(uint8_t b, uint32_t now_ms);
    void execute(uint32_t now_ms);
    uint8_t run(const Cmd& c, uint32_t now_ms);  // 0 = ok, else the error code
    uint8_t motion_cmd(const Cmd& c, uint32_t now_ms);
    uint8_t setting_cmd(const Cmd& c, uint32_t now_ms);
    uint8_t check_limits(const int32_t* dd, uint8_t first, uint8_t count);
    uint8_t save(const Settings& s);
    void estop();
    void soft_reset();
    void halt();
    void banner();
    void channel_limits(const char* prefix_P, uint8_t ch);  // begins a "[...CH:n|MIN:|MAX:" line
    void info();
    void show_settings();
    void status();

    Output& out_;
    Storage& storage_;
    Motion motion_;
    Settings settings_;
    char line_[arm_limits::LINE_MAX - 1];
    uint8_t len_ = 0;
    bool overflow_ = false;
    bool powered_ = false;
    bool latched_ = false;
    bool ee_valid_ = false;
    Mode mode_ = MODE_IDLE;
    uint8_t err_ch_ = 0;  // channel named in an error:4 detail
    uint16_t deadman_ms_ = arm_limits::DEADMAN_DEFAULT;
    uint16_t report_ms_ = 0;
    uint16_t seq_ = 0;
    uint32_t jog_deadline_ = 0;
    uint32_t next_report_ = 0;
    uint32_t last_tick_ = 0;
    int32_t speed_mdps_ = arm_limits::SPEED_DEFAULT_DD * 100;
};

#endif
