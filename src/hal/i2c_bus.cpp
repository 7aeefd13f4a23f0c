// I2C bus register helpers and the error vocabulary shared by every backend.
#include "adpilot/hal/i2c_bus.hpp"

#include <cerrno>
#include <cstring>

namespace adpilot::hal {

I2cErrorKind classify_i2c_error(int errno_value) noexcept {
  switch (errno_value) {
    case EREMOTEIO:
    case ENXIO:
      return I2cErrorKind::kNack;
    case ETIMEDOUT:
      return I2cErrorKind::kTimeout;
    case EAGAIN:
      return I2cErrorKind::kArbitration;
    case EBUSY:
      return I2cErrorKind::kBusy;
    case EINVAL:
    case EMSGSIZE:
    case EOPNOTSUPP:
      return I2cErrorKind::kRequest;
    default:
      return I2cErrorKind::kOther;
  }
}

const char* to_string(I2cErrorKind kind) noexcept {
  switch (kind) {
    case I2cErrorKind::kNack:
      return "nack";
    case I2cErrorKind::kTimeout:
      return "timeout";
    case I2cErrorKind::kArbitration:
      return "arbitration";
    case I2cErrorKind::kBusy:
      return "busy";
    case I2cErrorKind::kRequest:
      return "request";
    case I2cErrorKind::kOther:
      return "other";
  }
  return "other";
}

std::string describe_i2c_error(int errno_value) {
  std::string text = std::strerror(errno_value);
  text += " (errno " + std::to_string(errno_value) + "): ";
  switch (errno_value) {
    case EREMOTEIO:
    case ENXIO:
      text +=
          "the device did not acknowledge (NACK): check the bus number (header pins 3/5 are "
          "/dev/i2c-8 on the AGX Xavier), the address jumpers, the wiring, and that the board's "
          "VCC is on 3.3 V";
      break;
    case ETIMEDOUT:
      text += "the transfer timed out: a device is stretching the clock or holding the bus";
      break;
    case EAGAIN:
      text += "arbitration lost: another master is using the bus";
      break;
    case EBUSY:
      text += "the bus stayed busy too long";
      break;
    case EMSGSIZE:
      text += "the request is longer than one SMBus block (32 bytes)";
      break;
    case EINVAL:
      text += "the request is not a valid transfer for this backend";
      break;
    case EOPNOTSUPP:
      text += "the I2C adapter does not support this kind of transfer";
      break;
    default:
      text += "I2C transfer failed";
      break;
  }
  return text;
}

void I2cErrorCounters::record(int errno_value) noexcept {
  ++by_kind[static_cast<std::size_t>(classify_i2c_error(errno_value))];
  ++total;
  last_error_number = errno_value;
}

I2cStatus I2cBus::write_register(std::uint8_t reg, std::uint8_t value) noexcept {
  const std::uint8_t send[2] = {reg, value};
  return transfer(send, sizeof send, nullptr, 0);
}

I2cStatus I2cBus::write_registers(std::uint8_t first_reg, const std::uint8_t* values,
                                  std::size_t size) noexcept {
  if (size == 0 || size > kMaxBlockBytes || values == nullptr) {
    return I2cStatus::failure(size > kMaxBlockBytes ? EMSGSIZE : EINVAL);
  }
  std::uint8_t send[kMaxBlockBytes + 1];
  send[0] = first_reg;
  std::memcpy(send + 1, values, size);
  return transfer(send, size + 1, nullptr, 0);
}

I2cStatus I2cBus::read_register(std::uint8_t reg, std::uint8_t& value) noexcept {
  return transfer(&reg, 1, &value, 1);
}

I2cStatus I2cBus::read_registers(std::uint8_t first_reg, std::uint8_t* values,
                                 std::size_t size) noexcept {
  return transfer(&first_reg, 1, values, size);
}

}  // namespace adpilot::hal
