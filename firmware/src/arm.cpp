#include "arm.h"

#include "fw_port.h"

using namespace arm_limits;

namespace {

const uint8_t ESTOP = '!';
const uint8_t STATUS = '?';
const uint8_t RESET = 0x18;
const uint8_t MAX_VALUES = 8;
const uint8_t ALL_JOINTS = 0x1F;
const uint8_t GRIPPER = RC_CHANNELS - 1;

enum CmdId : uint8_t {
    C_P, C_M, C_J, C_G, C_F, C_H, C_I, C_S, C_X, C_D, C_R, C_T, C_L, C_E,
#ifdef ARM_TEST_HOOKS
    C_W,  // test builds only: hang the main loop (see arm_test_hang)
#endif
    C_BAD
};

enum Err : uint8_t {
    E_OK = 0,
    E_UNKNOWN = 1,
    E_SYNTAX = 2,
    E_CRC = 3,
    E_LIMIT = 4,
    E_COUNT = 5,
    E_LONG = 6,
    E_STOPPED = 7,
    E_LIMP = 8,
    E_SPEED = 9,
    E_SETTING = 10,
    E_EEPROM = 11,
    E_BUSY = 12,  // a setting that moves a servo ($T $L $E) while something moves
};

CmdId lookup(const char* t, uint8_t n) {
    if (n == 1) {
        switch (t[0]) {
            case 'P': return C_P;
            case 'M': return C_M;
            case 'J': return C_J;
            case 'G': return C_G;
            case 'F': return C_F;
            case 'H': return C_H;
            default: return C_BAD;
        }
    }
    if (n == 2 && t[0] == '$') {
        switch (t[1]) {
            case 'I': return C_I;
            case 'S': return C_S;
            case 'X': return C_X;
            case 'D': return C_D;
            case 'R': return C_R;
            case 'T': return C_T;
            case 'L': return C_L;
            case 'E': return C_E;
#ifdef ARM_TEST_HOOKS
            case 'W': return C_W;
#endif
            default: return C_BAD;
        }
    }
    return C_BAD;
}

int8_t hex_value(char c) {
    if (c >= '0' && c <= '9') return (int8_t)(c - '0');
    if (c >= 'A' && c <= 'F') return (int8_t)(c - 'A' + 10);
    return -1;
}

bool integral(int32_t dd) { return dd % 10 == 0; }

int32_t fastest_channel_dd() {
    int32_t v = 0;
    for (uint8_t i = 0; i < RC_CHANNELS; i++) {
        if (rc::VMAX_DD[i] > v) v = rc::VMAX_DD[i];
    }
    return v;
}

int32_t mdeg_to_dd(int32_t mdeg) {
    return mdeg >= 0 ? (mdeg + 50) / 100 : -((-mdeg + 50) / 100);
}

// Trim easing rate of channel ch with free_dd deci-degrees/s of its speed limit unused, in
// 1/1024 us per ms: free_dd/10 deg/s * (TICKS_Q16 * 125 / 65536) us/deg / 1000 * 1024, times
// TRIM_EASE (7/8): a margin for millis(), which now and then steps 2 ms at once.
// A trim never eases faster than 100 deg/s (2 deg per 20 ms servo frame), whatever the channel's
// VMAX (the gripper's is 180): a trim change is a correction, never a motion.
const int32_t TRIM_CAP_DD = 1000;

int32_t trim_rate_q10(uint8_t ch, int32_t free_dd) {
    return free_dd * (int32_t)rc::TICKS_Q16[ch] * 7 / 40960;
}

}  // namespace

ResetCause reset_cause_from_flags(uint8_t f) {
    if (f & 0x01) return RST_POWER_ON;
    if (f & 0x08) return RST_WATCHDOG;
    if (f & 0x04) return RST_BROWN_OUT;
    if (f & 0x02) return RST_PIN;
    return RST_UNKNOWN;
}

struct Arm::Cmd {
    CmdId id;
    uint8_t n;                 // number of positional values
    int32_t v[MAX_VALUES];     // tenths
    bool has_f;
    int32_t f;                 // tenths of deg/s
};

void Arm::begin(uint32_t now_ms, ResetCause cause) {
    cause_ = cause;
    ee_valid_ = settings_load(storage_, &settings_);
    for (uint8_t i = 0; i < RC_CHANNELS; i++) trim_now_[i] = settings_.trim_us[i];
    int32_t home[RC_CHANNELS];
    for (uint8_t i = 0; i < RC_CHANNELS; i++) home[i] = (int32_t)rc::HOME_DD[i] * 100;
    motion_.set_all(home);  // what a limp arm reports until P says where it is
    last_tick_ = now_ms;
    banner();
}

ArmState Arm::state() const {
    if (latched_) return ST_STOP;
    if (!powered_) return ST_LIMP;
    if (mode_ == MODE_MOVE) return ST_MOVE;
    if (mode_ == MODE_JOG) return ST_JOG;
    return ST_IDLE;
}

void Arm::feed(const uint8_t* data, uint8_t n, uint32_t now_ms) {
    // Realtime characters act before any line byte of the same read: a Ctrl-X discards
    // everything before it (the unread input), an E-stop refuses lines still unread.
    uint8_t start = 0;
    bool reset = false;
    for (uint8_t i = 0; i < n; i++) {
        if (data[i] == RESET) {
            start = (uint8_t)(i + 1);
            reset = true;
        }
    }
    for (uint8_t i = 0; i < n; i++) {
        if (data[i] == ESTOP) estop();
        if (data[i] == STATUS) status();
    }
    if (reset) soft_reset();
    for (uint8_t i = start; i < n; i++) {
        uint8_t b = data[i];
        if (b != ESTOP && b != STATUS && b != RESET) line_byte(b, now_ms);
    }
}

void Arm::realtime(uint8_t b) {
    if (b == ESTOP) estop_req_ = 1;
    if (b == STATUS) status_req_ = 1;
    if (b == RESET) reset_req_ = 1;
}

void Arm::service(uint32_t now_ms) {
    (void)now_ms;
    if (reset_req_) {
        reset_req_ = 0;
        soft_reset();
    }
    take_estop();
    if (status_req_) {
        status_req_ = 0;
        status();
    }
}

void Arm::take_estop() {
    if (!estop_req_) return;
    estop_req_ = 0;
    estop();
}

void Arm::tick(uint32_t now_ms) {
    take_estop();  // before any motion step: an E-stop noted meanwhile holds the pose it found
    uint32_t dt = now_ms - last_tick_;
    if (dt) {
        if (dt > 1000) dt = 1000;
        ease_trims(dt);
        motion_.update(dt);
        last_tick_ = now_ms;
    }
    if (mode_ == MODE_MOVE && !motion_.moving()) mode_ = MODE_IDLE;
    if (mode_ == MODE_JOG && (int32_t)(now_ms - jog_deadline_) >= 0) {
        // the deadman ends the jog stream: the joints J drives halt; a G move of the gripper
        // (channel 6) that is under way finishes, as it would have without the stream
        motion_.halt(0x1F);
        mode_ = motion_.moving() ? MODE_MOVE : MODE_IDLE;
    }
    if (report_ms_ && (int32_t)(now_ms - next_report_) >= 0) {
        status();
        next_report_ += report_ms_;
        if ((int32_t)(now_ms - next_report_) >= 0) next_report_ = now_ms + report_ms_;
    }
}

// A trim change moves a powered servo: the trim in the pulses eases toward the saved one at 7/8
// of the channel's VMAX (never over TRIM_CAP_DD), and only while the arm is at rest (powered,
// not latched, no servo moving): a trim never adds to a motion, and a move, a jog or a gripper
// move that starts while a trim eases pauses it until every servo is on its target again. Limp: nothing pulses, the saved
// trim applies at once. An E-stop ends the easing where it is (cut_trims).
void Arm::ease_trims(uint32_t dt) {
    bool rest = powered_ && !latched_ && !motion_.moving();
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
        int16_t goal = settings_.trim_us[ch];
        if (!powered_) trim_now_[ch] = goal;
        if (trim_now_[ch] == goal) {
            trim_frac_[ch] = 0;
            continue;
        }
        if (!rest) continue;
        int32_t free_dd = rc::VMAX_DD[ch];
        if (free_dd > TRIM_CAP_DD) free_dd = TRIM_CAP_DD;  // never over 2 deg per 20 ms frame
        int32_t acc = trim_frac_[ch] + (int32_t)dt * trim_rate_q10(ch, free_dd);
        int32_t step = acc >> 10;
        trim_frac_[ch] = (int16_t)(acc & 1023);
        int32_t d = (int32_t)goal - trim_now_[ch];
        if (d <= step && -d <= step) {
            trim_now_[ch] = goal;
            trim_frac_[ch] = 0;
        } else {
            trim_now_[ch] = (int16_t)(trim_now_[ch] + (d > 0 ? step : -step));
        }
    }
}

// An E-stop during a trim easing: the trim reached becomes the trim, in RAM and EEPROM, so
// nothing is left to ease in after $X. Only the changed bytes are written (eeprom_update_byte):
// a few ms, after the halt, with no pulse changing meanwhile.
void Arm::cut_trims() {
    if (!trims_easing()) return;
    Settings s = settings_;
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
        s.trim_us[ch] = trim_now_[ch];
        trim_frac_[ch] = 0;
    }
    settings_ = s;
    if (settings_save(storage_, s)) ee_valid_ = true;
}

bool Arm::trims_easing() const {
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
        if (trim_now_[ch] != settings_.trim_us[ch]) return true;
    }
    return false;
}

void Arm::halt() {
    motion_.halt();
    mode_ = MODE_IDLE;
}

void Arm::estop() {
    halt();
    latched_ = true;
    cut_trims();
}

void Arm::soft_reset() {
    len_ = 0;
    overflow_ = false;
    halt();
    banner();
}

void Arm::line_byte(uint8_t b, uint32_t now_ms) {
    if (b == '\n') {
        execute(now_ms);
        len_ = 0;
        overflow_ = false;
        return;
    }
    if (len_ < sizeof(line_)) {
        line_[len_++] = (char)b;
    } else {
        overflow_ = true;
    }
}

void Arm::execute(uint32_t now_ms) {
    take_estop();  // an E-stop that came while this line waited refuses it (error:7)
    uint8_t err = E_OK;
    err_ch_ = 0;
    uint8_t n = len_;
    if (n && line_[n - 1] == '\r') n--;
    Cmd c;
    c.id = C_BAD;
    c.n = 0;
    c.has_f = false;
    c.f = 0;
    bool has_crc = false;
    // Checksum: "BODY*HH", HH the CRC-8 of BODY in upper-case hex.
    for (uint8_t i = 0; i < n; i++) {
        if (line_[i] != '*') continue;
        int8_t hi = i + 3 == n ? hex_value(line_[i + 1]) : -1;
        int8_t lo = i + 3 == n ? hex_value(line_[i + 2]) : -1;
        if (hi < 0 || lo < 0 || crc8(line_, i) != (uint8_t)(hi << 4 | lo)) err = E_CRC;
        has_crc = true;
        n = i;
        break;
    }
    if (overflow_) err = E_LONG;
    // Tokens: the command word, then values separated by one or more spaces.
    uint8_t i = 0, tokens = 0;
    while (!err) {
        while (i < n && line_[i] == ' ') i++;
        if (i >= n) break;
        uint8_t s = i;
        while (i < n && line_[i] != ' ') i++;
        const char* t = line_ + s;
        uint8_t tl = (uint8_t)(i - s);
        if (tokens++ == 0) {
            c.id = lookup(t, tl);
            if (c.id == C_BAD) err = E_UNKNOWN;
        } else if (c.has_f) {
            err = E_SYNTAX;  // the speed token comes last
        } else if ((c.id == C_M || c.id == C_G) && t[0] == 'F') {
            c.has_f = true;
            if (!parse_deci(t + 1, (uint8_t)(tl - 1), &c.f)) err = E_SYNTAX;
        } else if (c.n >= MAX_VALUES) {
            err = E_COUNT;
        } else if (!parse_deci(t, tl, &c.v[c.n++])) {
            err = E_SYNTAX;
        }
    }
    if (!err && tokens == 0) {  // empty line: nothing to do, still answered once
        out_.put_P(FW_STR("ok\n"));
        return;
    }
    if (!err && !has_crc && c.id != C_I && c.id != C_S && c.id != C_H) err = E_CRC;
    if (!err) err = run(c, now_ms);
    if (!err) {
        out_.put_P(FW_STR("ok\n"));
        return;
    }
    out_.put_P(FW_STR("error:"));
    out_.put_uint(err);
    if (err == E_LIMIT) {
        out_.put_P(FW_STR(" ch"));
        out_.put_uint(err_ch_);
    }
    out_.newline();
}

uint8_t Arm::check_limits(const int32_t* dd, uint8_t first, uint8_t count) {
    for (uint8_t k = 0; k < count; k++) {
        uint8_t ch = (uint8_t)(first + k);
        if (dd[k] < settings_.min_dd[ch] || dd[k] > settings_.max_dd[ch]) {
            err_ch_ = (uint8_t)(ch + 1);
            return E_LIMIT;
        }
    }
    return E_OK;
}

uint8_t Arm::run(const Cmd& c, uint32_t now_ms) {
#ifdef ARM_TEST_HOOKS
    if (c.id == C_W) {
        if (c.n) return E_COUNT;
        out_.put_P(FW_STR("ok\n"));  // answered before the hang, like any accepted line
        arm_test_hang();
    }
#endif
    static const uint8_t counts_min[] = {6, 5, 5, 1, 1, 0, 0, 0, 0, 1, 1, 2, 3, 0};
    static const uint8_t counts_max[] = {6, 6, 5, 1, 1, 0, 0, 0, 0, 1, 1, 2, 3, 0};
    if (c.n < counts_min[c.id] || c.n > counts_max[c.id]) return E_COUNT;
    switch (c.id) {
        case C_P:
        case C_M:
        case C_J:
        case C_G: return motion_cmd(c, now_ms);
        case C_H: halt(); return E_OK;
        case C_X: latched_ = false; return E_OK;
        case C_I: info(); return E_OK;
        case C_S: show_settings(); return E_OK;
        default: return setting_cmd(c, now_ms);
    }
}

uint8_t Arm::motion_cmd(const Cmd& c, uint32_t now_ms) {
    if (latched_) return E_STOPPED;
    if (!powered_ && c.id != C_P) return E_LIMP;
    uint8_t first = c.id == C_G ? GRIPPER : 0;
    uint8_t err = check_limits(c.v, first, c.n);
    if (err) return err;
    int32_t speed = speed_mdps_;
    if (c.has_f) {
        int32_t vmax = c.id == C_G ? rc::VMAX_DD[GRIPPER] : fastest_channel_dd();
        if (c.f < 10 || c.f > vmax) return E_SPEED;
        speed = c.f * 100;
    }
    int32_t target[RC_CHANNELS];
    for (uint8_t k = 0; k < c.n; k++) target[first + k] = c.v[k] * 100;
    uint8_t mask = (uint8_t)(((1 << c.n) - 1) << first);
    switch (c.id) {
        case C_P:
            if (powered_) {  // already pulsing: never a jump, a move there at the sticky speed
                motion_.move_sync(target, mask, speed);
                mode_ = motion_.moving() ? MODE_MOVE : MODE_IDLE;
                break;
            }
            motion_.set_all(target);
            for (uint8_t i = 0; i < RC_CHANNELS; i++) trim_now_[i] = settings_.trim_us[i];
            powered_ = true;
            mode_ = MODE_IDLE;
            break;
        case C_M:
            motion_.move_sync(target, mask, speed);
            mode_ = motion_.moving() ? MODE_MOVE : MODE_IDLE;
            break;
        case C_J:
            motion_.move_each(target, mask, speed);
            mode_ = MODE_JOG;
            jog_deadline_ = now_ms + deadman_ms_;
            break;
        default:  // C_G: the gripper alone; a running jog stays a jog
            motion_.move_each(target, mask, speed);
            if (mode_ == MODE_IDLE && motion_.moving()) mode_ = MODE_MOVE;
            break;
    }
    return E_OK;
}

uint8_t Arm::save(const Settings& s) {
    if (!settings_save(storage_, s)) return E_EEPROM;
    settings_ = s;
    ee_valid_ = true;
    if (!powered_) {  // nothing pulses: the new trims apply at once (ease_trims otherwise)
        for (uint8_t i = 0; i < RC_CHANNELS; i++) trim_now_[i] = s.trim_us[i];
    }
    return E_OK;
}

uint8_t Arm::setting_cmd(const Cmd& c, uint32_t now_ms) {
    // ms, us and channel numbers are whole numbers ("100.0" is fine, "100.5" is not)
    uint8_t whole = c.id == C_L ? 1 : c.id == C_F ? 0 : c.n;
    for (uint8_t k = 0; k < whole; k++) {
        if (!integral(c.v[k])) return E_SYNTAX;
    }
    if (c.id == C_F) {
        if (c.v[0] < 10 || c.v[0] > fastest_channel_dd()) return E_SPEED;
        speed_mdps_ = c.v[0] * 100;
        if (mode_ == MODE_JOG) {  // a running jog follows the new speed at once
            int32_t t[RC_CHANNELS];
            for (uint8_t i = 0; i < RC_CHANNELS; i++) t[i] = motion_.target(i);
            motion_.move_each(t, ALL_JOINTS, speed_mdps_);
        }
        return E_OK;
    }
    // Settings that move a servo are motion: $T and $E change where a powered servo points, $L
    // where it may; none while latched (the trim would ease in after $X) or while any servo
    // moves (a move, a jog, the gripper, a trim still easing). A jog stream holding still at
    // its target moves nothing: accepted, and its next moving J pauses the easing (ease_trims).
    // Limp: nothing pulses, all fine.
    if (c.id == C_T || c.id == C_L || c.id == C_E) {
        if (latched_) return E_STOPPED;
        if (powered_ && (motion_.moving() || trims_easing())) return E_BUSY;
    }
    if (c.id == C_E) {
        Settings s;
        s.set_defaults();
        return save(s);
    }
    int32_t a = c.v[0] / 10;
    if (c.id == C_D) {
        if (a < 100 || a > 5000) return E_SETTING;
        deadman_ms_ = (uint16_t)a;
        return E_OK;
    }
    if (c.id == C_R) {
        if (a != 0 && (a < 20 || a > 5000)) return E_SETTING;
        report_ms_ = (uint16_t)a;
        next_report_ = now_ms + report_ms_;
        return E_OK;
    }
    // $T ch us, $L ch min max
    if (a < 1 || a > RC_CHANNELS) return E_SETTING;
    uint8_t ch = (uint8_t)(a - 1);
    Settings s = settings_;
    if (c.id == C_T) {
        int32_t us = c.v[1] / 10;
        if (us < -eeprom_layout::TRIM_MAX_US || us > eeprom_layout::TRIM_MAX_US) return E_SETTING;
        s.trim_us[ch] = (int16_t)us;
    } else {
        int32_t lo = c.v[1], hi = c.v[2];
        if (lo < rc::MIN_DD[ch] || hi > rc::MAX_DD[ch] || lo > hi) return E_SETTING;
        s.min_dd[ch] = (int16_t)lo;
        s.max_dd[ch] = (int16_t)hi;
    }
    return save(s);
}

void Arm::banner() {
    out_.begin_report();
    out_.put_P(FW_STR("[ARMPENDANT 1 firmware " FW_VERSION "|RST:"));
    switch (cause_) {
        case RST_POWER_ON: out_.put_P(FW_STR("power-on")); break;
        case RST_PIN: out_.put_P(FW_STR("reset-pin")); break;
        case RST_WATCHDOG: out_.put_P(FW_STR("watchdog")); break;
        case RST_BROWN_OUT: out_.put_P(FW_STR("brown-out")); break;
        default: out_.put_P(FW_STR("unknown")); break;
    }
    out_.put_char(']');
    out_.end_report();
}

void Arm::channel_limits(const char* prefix_P, uint8_t ch) {
    out_.begin_report();
    out_.put_P(prefix_P);
    out_.put_field(FW_STR("CH:"), (int32_t)(ch + 1) * 10);
    out_.put_field(FW_STR("|MIN:"), settings_.min_dd[ch]);
    out_.put_field(FW_STR("|MAX:"), settings_.max_dd[ch]);
}

void Arm::info() {
    out_.begin_report();
    out_.put_P(FW_STR("[INFO|FW:armpendant-uno|V:" FW_VERSION "|P:1|CH:6"));
    out_.put_field(FW_STR("|RX:"), (int32_t)RX_WINDOW * 10);
    out_.put_field(FW_STR("|DM:"), (int32_t)deadman_ms_ * 10);
    out_.put_field(FW_STR("|EE:"), ee_valid_ ? 10 : 0);
    out_.put_char(']');
    out_.end_report();
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
        channel_limits(FW_STR("["), ch);
        out_.put_field(FW_STR("|VMAX:"), rc::VMAX_DD[ch]);
        out_.put_field(FW_STR("|HOME:"), rc::HOME_DD[ch]);
        out_.put_char(']');
        out_.end_report();
    }
}

void Arm::show_settings() {
    out_.begin_report();
    out_.put_field(FW_STR("[SET|DM:"), (int32_t)deadman_ms_ * 10);
    out_.put_field(FW_STR("|RP:"), (int32_t)report_ms_ * 10);
    out_.put_field(FW_STR("|F:"), speed_mdps_ / 100);
    out_.put_field(FW_STR("|EE:"), ee_valid_ ? 10 : 0);
    out_.put_char(']');
    out_.end_report();
    for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
        channel_limits(FW_STR("[SET|"), ch);
        out_.put_field(FW_STR("|TRIM:"), (int32_t)settings_.trim_us[ch] * 10);
        out_.put_char(']');
        out_.end_report();
    }
}

void Arm::status() {
    out_.begin_report();
    switch (state()) {
        case ST_LIMP: out_.put_P(FW_STR("<Limp")); break;
        case ST_IDLE: out_.put_P(FW_STR("<Idle")); break;
        case ST_MOVE: out_.put_P(FW_STR("<Move")); break;
        case ST_JOG: out_.put_P(FW_STR("<Jog")); break;
        case ST_STOP: out_.put_P(FW_STR("<Stop")); break;
    }
    for (uint8_t which = 0; which < 2; which++) {
        out_.put_P(which ? FW_STR("|T:") : FW_STR("|A:"));
        for (uint8_t ch = 0; ch < RC_CHANNELS; ch++) {
            if (ch) out_.put_char(',');
            int32_t m = which ? motion_.target(ch) : motion_.pos(ch);
            out_.put_deci(mdeg_to_dd(m));
        }
    }
    out_.put_P(FW_STR("|N:"));
    out_.put_uint(seq_++);
    out_.put_P(FW_STR(">"));
    out_.end_report();
}
