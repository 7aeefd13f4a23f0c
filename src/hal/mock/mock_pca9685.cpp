// MockPca9685: the PCA9685 register file and output model (see the header for what is covered).
#include "adpilot/hal/mock/mock_pca9685.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace adpilot::hal::mock {
namespace {
constexpr std::int64_t kOscillatorStartupUs = 500;  // §7.3.1 note: 500 µs max after SLEEP = 0
constexpr std::uint8_t kPrescaleFloor = 3;          // §7.3.5: the hardware forces >= 3
}  // namespace

MockPca9685::MockPca9685(double oscillator_hz) : oscillator_hz_(oscillator_hz) {
  log_.reserve(4096);
  faults_.reserve(16);
  power_on_reset();
  changes_.fill(0);
}

void MockPca9685::power_on_reset() noexcept {
  // Power-on values, datasheet Table 4 (and the i2cdump in jetbot#45: 11 04 e2 e4 e8 e0 ... 1e).
  regs_.fill(0);
  regs_[kMode1] = kSleep | kAllCall;  // 0x11
  regs_[kMode2] = 0x04;               // OUTDRV
  regs_[0x02] = 0xE2;
  regs_[0x03] = 0xE4;
  regs_[0x04] = 0xE8;
  regs_[0x05] = 0xE0;
  for (int ch = 0; ch < kChannels; ++ch) {
    regs_[kLed0 + 4 * ch + 3] = kFullBit;  // LEDn_OFF_H bit 4: every output full-off
  }
  regs_[kPreScale] = 0x1E;
  restart_pending_ = false;
  wake_time_us_ = now_us_;
  latch_all();
}

std::uint8_t MockPca9685::next_register(std::uint8_t reg) noexcept {
  // Table 3 note: auto-increment past register 69 (0x45) points to MODE1; it also works from 250
  // (0xFA) to 254 (0xFE), then rolls over to register 0.
  if (reg == kLastLed || reg >= kPreScale) {
    return kMode1;
  }
  return static_cast<std::uint8_t>(reg + 1);
}

std::uint8_t MockPca9685::register_value(std::uint8_t reg) const noexcept {
  if (reg == kMode1) {
    return static_cast<std::uint8_t>(regs_[kMode1] | (restart_pending_ ? kRestart : 0));
  }
  if (reg >= kAllLed && reg < kPreScale) {
    return 0;  // ALL_LED_* are write / read zero (Table 3)
  }
  return regs_[reg];
}

bool MockPca9685::oscillator_stable() const noexcept {
  return !sleeping() && now_us_ - wake_time_us_ >= kOscillatorStartupUs;
}

double MockPca9685::frequency_hz() const noexcept {
  return oscillator_hz_ / (4096.0 * (static_cast<double>(regs_[kPreScale]) + 1.0));
}

MockPca9685::ChannelOutput MockPca9685::output(int channel) const noexcept {
  ChannelOutput out;
  if (channel < 0 || channel >= kChannels) {
    return out;
  }
  const auto& r = latched_[static_cast<std::size_t>(channel)];
  out.on_count = static_cast<std::uint16_t>(((r[1] & 0x0F) << 8) | r[0]);
  out.off_count = static_cast<std::uint16_t>(((r[3] & 0x0F) << 8) | r[2]);
  const bool running = !sleeping() && !restart_pending_;
  const double tick_us = 1e6 * (static_cast<double>(regs_[kPreScale]) + 1.0) / oscillator_hz_;
  if ((r[3] & kFullBit) != 0) {  // full OFF has precedence over full ON (§7.3.3)
    out.kind = ChannelOutput::Kind::kOff;
    return out;
  }
  if ((r[1] & kFullBit) != 0) {
    out.kind = ChannelOutput::Kind::kOn;
    out.pulse_us = running ? 4096.0 * tick_us : 0.0;
    return out;
  }
  out.kind = ChannelOutput::Kind::kPulse;
  // ON == OFF gives a constant LOW output (§7.3.4 forbids programming it).
  const int high_counts = (out.off_count - out.on_count + 4096) % 4096;
  out.pulse_us = running ? high_counts * tick_us : 0.0;
  return out;
}

std::uint32_t MockPca9685::output_changes(int channel) const noexcept {
  return channel >= 0 && channel < kChannels ? changes_[static_cast<std::size_t>(channel)] : 0;
}

bool MockPca9685::any_channel_active() const noexcept {
  for (const auto& r : latched_) {
    if ((r[3] & kFullBit) == 0) {
      return true;
    }
  }
  return false;
}

void MockPca9685::latch(int channel) noexcept {
  std::array<std::uint8_t, 4> now{};
  std::memcpy(now.data(), &regs_[kLed0 + 4 * channel], 4);
  auto& old = latched_[static_cast<std::size_t>(channel)];
  if (now != old) {
    ++changes_[static_cast<std::size_t>(channel)];
    old = now;
    const bool full = (now[1] & kFullBit) != 0 || (now[3] & kFullBit) != 0;
    if (!full && now[0] == now[2] && (now[1] & 0x0F) == (now[3] & 0x0F)) {
      ++violations_.on_equals_off;
    }
  }
}

void MockPca9685::latch_all() noexcept {
  for (int ch = 0; ch < kChannels; ++ch) {
    latch(ch);
  }
}

void MockPca9685::write_mode1(std::uint8_t value) noexcept {
  const std::uint8_t old = regs_[kMode1];
  const bool was_sleeping = (old & kSleep) != 0;
  const bool will_sleep = (value & kSleep) != 0;
  // Bit 7 is not stored: it reads the RESTART state. EXTCLK is sticky (only SWRST / power clear
  // it).
  const std::uint8_t stored = static_cast<std::uint8_t>((value & 0x7F) | (old & kExtClk));
  if (!was_sleeping && will_sleep && any_channel_active()) {
    restart_pending_ = true;  // §7.3.1.1: RESTART reads 1 after sleeping with active channels
  }
  if (was_sleeping && !will_sleep) {
    wake_time_us_ = now_us_;
  }
  regs_[kMode1] = stored;
  if ((value & kRestart) != 0 && !will_sleep) {
    // §7.3.1.1: "The SLEEP bit must be logic 0 for at least 500 µs before a logic 1 is written
    // into the RESTART bit."
    if (now_us_ - wake_time_us_ < kOscillatorStartupUs) {
      ++violations_.restart_too_early;
    }
    restart_pending_ = false;  // writing 1 restarts the channels and clears the bit
  }
}

void MockPca9685::write_byte(std::uint8_t reg, std::uint8_t value) noexcept {
  const bool och = (regs_[kMode2] & kOch) != 0;
  if (reg == kMode1) {
    write_mode1(value);
  } else if (reg == kMode2) {
    regs_[reg] = value & 0x1F;  // bits 7:5 reserved, read-only 0
  } else if (reg >= 0x02 && reg <= 0x05) {
    regs_[reg] = value & 0xFE;  // sub / all-call addresses: bit 0 read-only 0
  } else if (reg >= kLed0 && reg <= kLastLed) {
    regs_[reg] = value;
    pwm_written_ = true;
    if (och && (reg - kLed0) % 4 == 3) {
      latch((reg - kLed0) / 4);  // OCH = 1: the channel changes on the ACK of its last register
    }
  } else if (reg >= kAllLed && reg < kPreScale) {
    // §7.3.4: ALL_LED registers load the same register of every channel.
    for (int ch = 0; ch < kChannels; ++ch) {
      regs_[kLed0 + 4 * ch + (reg - kAllLed)] = value;
    }
    pwm_written_ = true;
    if (och && reg == kPreScale - 1) {
      latch_all();
    }
  } else if (reg == kPreScale) {
    if (!sleeping()) {
      ++violations_.prescale_while_awake;  // §7.3.5: writes are blocked while SLEEP = 0
    } else {
      regs_[reg] = std::max(value, kPrescaleFloor);
    }
  } else if (reg == kTestMode) {
    ++violations_.test_mode_write;
    regs_[reg] = value;
  }
}

void MockPca9685::record(const Transaction& t) noexcept {
  if (logging_ && (log_.size() < log_.capacity())) {
    log_.push_back(t);
  } else if (logging_) {
    try {
      log_.push_back(t);
    } catch (...) {  // out of memory: the log is best effort
    }
  }
}

void MockPca9685::fail_transfer(std::uint64_t nth, int errno_value, std::size_t accepted_bytes) {
  Fault f;
  f.transfer = transfers_ + nth;
  f.errno_value = errno_value;
  f.accepted_bytes = accepted_bytes;
  faults_.push_back(f);
}

void MockPca9685::reset_before_transfer(std::uint64_t nth) {
  Fault f;
  f.transfer = transfers_ + nth;
  f.reset = true;
  faults_.push_back(f);
}

void MockPca9685::clear_faults() noexcept {
  faults_.clear();
  fail_all_errno_ = 0;
}

// The injected fault of transfer `index` (a reset happens here), or fail_all's errno. Returns the
// errno (0: none) and, for a partial transfer, the data bytes taken first.
int MockPca9685::injected_error(std::uint64_t index, std::size_t* accepted) {
  int error = 0;
  *accepted = 0;
  for (auto it = faults_.begin(); it != faults_.end();) {
    if (it->transfer != index) {
      ++it;
      continue;
    }
    if (it->reset) {
      power_on_reset();
    } else {
      error = it->errno_value;
      *accepted = it->accepted_bytes;
    }
    it = faults_.erase(it);
  }
  if (fail_all_errno_ != 0) {
    error = fail_all_errno_;
    *accepted = 0;
  }
  return error;
}

// The same request rules as LinuxI2cBus, so tests cannot pass on requests the real bus refuses.
int MockPca9685::request_error(const std::uint8_t* send, std::size_t send_size,
                               const std::uint8_t* recv, std::size_t recv_size) noexcept {
  if (send == nullptr || send_size == 0 || (recv_size > 0 && (send_size != 1 || recv == nullptr))) {
    return EINVAL;
  }
  if (send_size - 1 > kMaxBlockBytes || recv_size > kMaxBlockBytes) {
    return EMSGSIZE;
  }
  if (reserved(send[0])) {
    ++violations_.reserved_access;
    return EREMOTEIO;  // "reserved addresses will not be acknowledged" (Table 3)
  }
  return 0;
}

// A register read from `reg` on (auto-increment as MODE1.AI says), logged in `t`.
void MockPca9685::apply_read(std::uint8_t reg, std::uint8_t* recv, std::size_t recv_size,
                             Transaction& t) noexcept {
  for (std::size_t i = 0; i < recv_size; ++i) {
    recv[i] = register_value(reg);
    t.data[i] = recv[i];
    if (auto_increment()) {
      reg = next_register(reg);
    }
  }
  t.size = static_cast<std::uint8_t>(recv_size);
}

// `n` data bytes written from `reg` on, then the STOP: with OCH = 0 the outputs change now
// (§7.3.2); a PWM register write followed by STOP also clears RESTART (§7.3.1.1).
void MockPca9685::apply_write(std::uint8_t reg, const std::uint8_t* data, std::size_t n) noexcept {
  pwm_written_ = false;
  for (std::size_t i = 0; i < n; ++i) {
    write_byte(reg, data[i]);
    if (auto_increment()) {
      reg = next_register(reg);
    }
  }
  if (pwm_written_) {
    restart_pending_ = false;
    if ((regs_[kMode2] & kOch) == 0) {
      latch_all();
    }
  }
}

I2cStatus MockPca9685::transfer(const std::uint8_t* send, std::size_t send_size, std::uint8_t* recv,
                                std::size_t recv_size) noexcept {
  const std::uint64_t index = ++transfers_;
  Transaction t;
  t.index = index;
  t.time_us = now_us_;
  t.read = recv_size > 0;
  t.start_register = send != nullptr && send_size > 0 ? send[0] : 0;
  std::size_t accepted = 0;
  int error = injected_error(index, &accepted);
  if (error == 0) {
    error = request_error(send, send_size, recv, recv_size);
  }
  const std::size_t data_size = send_size > 0 ? send_size - 1 : 0;
  if (!t.read && send != nullptr && send_size <= kMaxBlockBytes + 1) {
    t.size = static_cast<std::uint8_t>(data_size);
    std::memcpy(t.data.data(), send + 1, data_size);
  }
  if (error != 0 && accepted == 0) {
    t.error_number = error;
    record(t);
    return I2cStatus::failure(error);
  }
  if (t.read) {
    apply_read(send[0], recv, recv_size, t);
  } else {
    apply_write(send[0], send + 1, error != 0 ? std::min(accepted, data_size) : data_size);
  }
  t.error_number = error;
  record(t);
  return error != 0 ? I2cStatus::failure(error) : I2cStatus::success();
}

}  // namespace adpilot::hal::mock
