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

enum ArmState : uint8_t { ST_LIMP, ST_IDLE, ST_MOVE, ST_JOG, ST_STOP };

// Why the board started, for the banner's RST: field.
enum ResetCause : uint8_t { RST_UNKNOWN, RST_POWER_ON, RST_PIN, RST_WATCHDOG, RST_BROWN_OUT };

// The cause from the AVR's MCUSR flags (PORF 0x01, EXTRF 0x02, BORF 0x04, WDRF 0x08). Power-on
// wins (the other flags are meaningless after it), then watchdog, brown-out, reset pin; no flag
// at all (a jump to address 0, or a bootloader that cleared MCUSR) is unknown.
ResetCause reset_cause_from_flags(uint8_t mcusr);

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

    // load EEPROM settings, print the banner (with why the board started); state Limp
    void begin(uint32_t now_ms, ResetCause cause = RST_UNKNOWN);
    // Received bytes, realtime ones included: these act before the line bytes of the same call
    // (the host tests' model of bytes that were all waiting unread).
    void feed(const uint8_t* data, uint8_t n, uint32_t now_ms);
    void tick(uint32_t now_ms);  // advance motion and trims, deadman, automatic status

    // Realtime bytes straight from the UART receive interrupt (the AVR main): realtime() only
    // notes the byte (safe inside the interrupt); service() acts on what was noted: Ctrl-X,
    // E-stop, status. A noted E-stop is also applied before every line is executed and before
    // every motion step, so nothing the main loop was doing when the byte came moves on.
    static bool is_realtime(uint8_t b) { return b == '!' || b == '?' || b == 0x18; }
    void realtime(uint8_t b);
    bool realtime_pending() const { return estop_req_ | status_req_ | reset_req_; }
    bool reset_pending() const { return reset_req_; }
    void service(uint32_t now_ms);

    ArmState state() const;
    bool powered() const { return powered_; }
    uint16_t pulse_ticks(uint8_t ch) const {
        return ::pulse_ticks(ch, motion_.pos(ch), trim_now_[ch]);
    }
    // A trim change eases the pulse toward the new trim, only while nothing else moves (see
    // ease_trims); true until it is there.
    bool trims_easing() const;
    int16_t trim_now(uint8_t ch) const { return trim_now_[ch]; }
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
    void take_estop();  // apply an E-stop noted by realtime()
    void ease_trims(uint32_t dt_ms);
    void cut_trims();     // an E-stop ends a trim easing where it is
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
    int16_t trim_now_[RC_CHANNELS] = {0};  // trim in the pulses now (us), easing to settings_
    int16_t trim_frac_[RC_CHANNELS] = {0};  // carried sub-microsecond easing, 1/1024 us
    ResetCause cause_ = RST_UNKNOWN;
    // set by realtime() (the receive interrupt), cleared by the main loop
    volatile uint8_t estop_req_ = 0;
    volatile uint8_t status_req_ = 0;
    volatile uint8_t reset_req_ = 0;
};

#endif
