// Neutral on a fatal signal: pre-computed LEDn messages, written from the handler with write(2) /
// ioctl(2) only (both async-signal-safe system calls; nothing here allocates, locks or uses stdio).
#include "adpilot/runtime/fatal_neutral.hpp"

#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <stdexcept>
#include <string>
#include <system_error>

#include "adpilot/hal/linux/linux_i2c_bus.hpp"

namespace adpilot::runtime {
namespace {

constexpr int kFatalSignals[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
constexpr int kFatalSignalCount = sizeof kFatalSignals / sizeof kFatalSignals[0];

// Everything the handler reads, filled before the handlers are installed.
struct Armed {
  int fd = -1;
  int count = 0;
  FatalTransport transport = FatalTransport::kWrite;
  std::array<LedMessage, drivers::pca9685::kChannels> messages{};
  std::array<i2c_smbus_data, drivers::pca9685::kChannels> smbus_data{};
  std::array<i2c_smbus_ioctl_data, drivers::pca9685::kChannels> smbus{};
  struct sigaction previous[kFatalSignalCount] = {};
  bool installed = false;
};
Armed g_armed;
volatile sig_atomic_t g_active = 0;

// A stack for the handler when the fault is a stack overflow (main thread only: sigaltstack is
// per thread).
alignas(16) unsigned char g_alt_stack[64 * 1024];

extern "C" void on_fatal_signal(int sig) {
  const int saved_errno = errno;
  if (g_active != 0) {
    for (int i = 0; i < g_armed.count; ++i) {
      for (int attempt = 0; attempt < 3; ++attempt) {
        long r = 0;
        if (g_armed.transport == FatalTransport::kWrite) {
          r = ::write(g_armed.fd, g_armed.messages[static_cast<std::size_t>(i)].data(),
                      sizeof(LedMessage));
        } else {
          r = ::ioctl(g_armed.fd, I2C_SMBUS, &g_armed.smbus[static_cast<std::size_t>(i)]);
        }
        if (r >= 0 || errno != EINTR) {
          break;
        }
      }
    }
  }
  // SA_RESETHAND already made the action SIG_DFL; set it again in case the flag was dropped,
  // then re-raise: the signal is blocked in here, so it is delivered when the handler returns
  // (for a fault, the faulting instruction also runs again and faults under SIG_DFL).
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  ::sigaction(sig, &dfl, nullptr);
  ::raise(sig);
  errno = saved_errno;
}

}  // namespace

FatalNeutralPlan make_fatal_neutral_plan(const drivers::Pca9685Config& chip,
                                         const NeutralOutput* outputs, int count) {
  chip.validate();
  if (outputs == nullptr || count < 1 || count > drivers::pca9685::kChannels) {
    throw std::invalid_argument("fatal-signal neutral: 1..16 channels, got " +
                                std::to_string(count));
  }
  const std::uint8_t prescale =
      drivers::pca9685::prescale_for(chip.frequency_hz, chip.oscillator_hz);
  FatalNeutralPlan plan;
  for (int i = 0; i < count; ++i) {
    const NeutralOutput& o = outputs[i];
    if (o.channel < 0 || o.channel >= drivers::pca9685::kChannels) {
      throw std::invalid_argument("fatal-signal neutral: channel " + std::to_string(o.channel) +
                                  " is not 0..15");
    }
    if (!std::isfinite(o.pulse_us) || o.pulse_us <= 0.0) {
      throw std::invalid_argument("fatal-signal neutral: pulse " + std::to_string(o.pulse_us) +
                                  " us is not a positive number");
    }
    const drivers::pca9685::ChannelRegisters r = drivers::pca9685::encode_pulse(
        drivers::pca9685::pulse_us_to_counts(o.pulse_us, prescale, chip.oscillator_hz));
    plan.messages[static_cast<std::size_t>(i)] = {drivers::pca9685::led_on_l(o.channel), r[0], r[1],
                                                  r[2], r[3]};
  }
  plan.count = count;
  return plan;
}

FatalTransport detect_fatal_transport(int fd) noexcept {
  unsigned long funcs = 0;
  if (::ioctl(fd, I2C_FUNCS, &funcs) != 0) {
    return FatalTransport::kWrite;  // not an i2c-dev node: a pipe or file stands in for the chip
  }
  return (funcs & I2C_FUNC_I2C) != 0 ? FatalTransport::kWrite : FatalTransport::kSmbusBlock;
}

void arm_fatal_neutral(int fd, const FatalNeutralPlan& plan, FatalTransport transport) {
  if (fd < 0 || plan.count < 1 || plan.count > drivers::pca9685::kChannels) {
    throw std::invalid_argument("arm_fatal_neutral: no descriptor or no channels");
  }
  g_active = 0;  // a signal while the plan is rewritten writes nothing rather than half a plan
  std::atomic_signal_fence(std::memory_order_seq_cst);  // ... so no store below moves above it
  g_armed.fd = fd;
  g_armed.count = plan.count;
  g_armed.transport = transport;
  g_armed.messages = plan.messages;
  for (int i = 0; i < plan.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    i2c_smbus_data& d = g_armed.smbus_data[k];
    d.block[0] = 4;  // I2C_SMBUS_I2C_BLOCK_DATA: block[0] is the length, then the data
    for (std::size_t b = 0; b < 4; ++b) {
      d.block[b + 1] = plan.messages[k][b + 1];
    }
    g_armed.smbus[k] =
        i2c_smbus_ioctl_data{I2C_SMBUS_WRITE, plan.messages[k][0], I2C_SMBUS_I2C_BLOCK_DATA, &d};
  }
  stack_t ss{};
  ss.ss_sp = g_alt_stack;
  ss.ss_size = sizeof g_alt_stack;
  ss.ss_flags = 0;
  const bool alt = ::sigaltstack(&ss, nullptr) == 0;
  struct sigaction sa {};
  sa.sa_handler = on_fatal_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND | (alt ? SA_ONSTACK : 0);
  for (int i = 0; i < kFatalSignalCount; ++i) {
    struct sigaction* keep = g_armed.installed ? nullptr : &g_armed.previous[i];
    if (::sigaction(kFatalSignals[i], &sa, keep) != 0) {
      throw std::system_error(errno, std::generic_category(), "sigaction (fatal signals)");
    }
  }
  g_armed.installed = true;
  std::atomic_signal_fence(std::memory_order_seq_cst);  // the plan is complete before it is active
  g_active = 1;
}

void disarm_fatal_neutral() noexcept {
  g_active = 0;
  std::atomic_signal_fence(std::memory_order_seq_cst);
  if (!g_armed.installed) {
    return;
  }
  for (int i = 0; i < kFatalSignalCount; ++i) {
    ::sigaction(kFatalSignals[i], &g_armed.previous[i], nullptr);
  }
  g_armed.installed = false;
  g_armed.fd = -1;
}

FatalNeutralGuard::FatalNeutralGuard(const std::string& device_path, std::uint8_t address,
                                     const FatalNeutralPlan& plan) {
  fd_ = ::open(device_path.c_str(), O_RDWR | O_CLOEXEC | O_NOCTTY);
  if (fd_ < 0) {
    const int e = errno;
    throw std::system_error(e, std::generic_category(),
                            hal::linux_::i2c_setup_error_message(device_path, address,
                                                                 "open (fatal-signal neutral)", e));
  }
  if (::ioctl(fd_, I2C_SLAVE, static_cast<unsigned long>(address)) < 0) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw std::system_error(e, std::generic_category(),
                            hal::linux_::i2c_setup_error_message(
                                device_path, address, "I2C_SLAVE (fatal-signal neutral)", e));
  }
  transport_ = detect_fatal_transport(fd_);
  arm_fatal_neutral(fd_, plan, transport_);
}

FatalNeutralGuard::~FatalNeutralGuard() {
  disarm_fatal_neutral();
  if (fd_ >= 0) {
    ::close(fd_);
  }
}

}  // namespace adpilot::runtime
