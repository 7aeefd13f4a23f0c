// The real I2C backend: one device address on a Linux i2c-dev adapter (/dev/i2c-N), driven
// through libi2c's SMBus calls (i2c-tools >= 4.0). Register reads and writes only; there is no
// zero-length "probe" write anywhere (it holds SCL low for ~10 s on Tegra, pca9685.md §3.4).
#pragma once

#include <cstdint>
#include <string>

#include "adpilot/hal/i2c_bus.hpp"

// Namespace linux_ (folder linux/): `linux` itself is a predefined macro in GNU dialects.
namespace adpilot::hal::linux_ {

struct LinuxI2cBusConfig {
  int bus = 8;                  // /dev/i2c-<bus>; header pins 3/5 of the AGX Xavier are bus 8
  std::uint8_t address = 0x40;  // 7-bit device address, 0x03..0x77
  std::string device_path;      // overrides /dev/i2c-<bus> when not empty
  int max_attempts = 3;         // per transfer, 1 = no retry (pca9685.md §3.5 rule 2)
  int retry_backoff_us = 500;   // pause between attempts
};

class LinuxI2cBus final : public I2cBus {
 public:
  // Opens the adapter, checks its SMBus functionality (I2C_FUNCS) and binds the address with
  // I2C_SLAVE (never I2C_SLAVE_FORCE). Setup only: throws std::invalid_argument for a bad config
  // and std::system_error (the errno kept as its code) with a message that says what to do:
  // a missing node (load i2c-dev), permissions (the i2c group), EBUSY (a kernel driver owns
  // this address). Does not touch the device itself.
  explicit LinuxI2cBus(const LinuxI2cBusConfig& config);
  ~LinuxI2cBus() override;
  LinuxI2cBus(const LinuxI2cBus&) = delete;
  LinuxI2cBus& operator=(const LinuxI2cBus&) = delete;

  // One SMBus transaction: 1 byte → send byte (sets the register pointer), 2 → write byte data,
  // 3..33 → I2C block write; read 1 → read byte data, 2..32 → I2C block read. Transient failures
  // (NACK, timeout, arbitration, EIO, busy) are retried up to max_attempts with retry_backoff_us
  // between tries: callers only send idempotent whole-register writes. Never throws, never
  // allocates; worst case blocks max_attempts × (adapter timeout + backoff).
  I2cStatus transfer(const std::uint8_t* send, std::size_t send_size, std::uint8_t* recv,
                     std::size_t recv_size) noexcept override;

  const std::string& device_path() const noexcept { return path_; }
  std::uint8_t address() const noexcept { return address_; }
  // Failed attempts by class (each retry that failed counts once), and the last errno.
  const I2cErrorCounters& errors() const noexcept { return errors_; }
  std::uint64_t transfers() const noexcept { return transfers_; }
  std::uint64_t retries() const noexcept { return retries_; }

 private:
  int attempt(const std::uint8_t* send, std::size_t send_size, std::uint8_t* recv,
              std::size_t recv_size) noexcept;

  std::string path_;
  std::uint8_t address_;
  int max_attempts_;
  int retry_backoff_us_;
  int fd_ = -1;
  I2cErrorCounters errors_;
  std::uint64_t transfers_ = 0;
  std::uint64_t retries_ = 0;
};

// The message LinuxI2cBus throws when `step` ("open", "I2C_FUNCS", "I2C_SLAVE") fails with
// `errno_value`; exposed so tests can check the advice for errors this machine cannot produce.
std::string i2c_setup_error_message(const std::string& path, std::uint8_t address,
                                    const std::string& step, int errno_value);

}  // namespace adpilot::hal::linux_
