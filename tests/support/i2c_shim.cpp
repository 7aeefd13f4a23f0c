// Test-only LD_PRELOAD library: makes a plain file behave as an i2c-dev node with a PCA9685 on it,
// so the real binaries (adpilot pwm, adpilotd on the car path) run their real LinuxI2cBus code.
//   ADPILOT_I2C_SHIM_NODE  the file that stands in for /dev/i2c-N (compared by device and inode)
//   ADPILOT_I2C_SHIM_LOG   every SMBus write is appended here as one line "W <reg> <byte>...\n"
//                          (decimal), every failed or unknown request as "E ...".
//   ADPILOT_I2C_SHIM_SMBUS_ONLY  when set, I2C_FUNCS reports no plain-I2C support.
// ioctl() on that file answers I2C_FUNCS (plain I2C + SMBus emulation), I2C_SLAVE, and I2C_SMBUS
// against a 256-byte register file with the chip's power-on values (datasheet Table 3 / §7.3.1:
// MODE1 0x11, MODE2 0x04, PRE_SCALE 0x1E, every LEDn_OFF_H 0x10 = full off) and the RESTART bit
// reading back 0. write(2) is not intercepted: bytes written to the node land in the file, which
// is how a test sees what the fatal-signal handler sent. Every other descriptor goes to the real
// ioctl. Not thread-safe beyond what the binaries need (one thread drives the bus).
#include <dlfcn.h>
#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>

extern "C" int ioctl(int fd, unsigned long request, ...) noexcept;

namespace {

using RealIoctl = int (*)(int, unsigned long, ...);

unsigned char g_regs[256];
bool g_initialised = false;

void power_on() {
  std::memset(g_regs, 0, sizeof g_regs);
  g_regs[0x00] = 0x11;  // MODE1: SLEEP | ALLCALL
  g_regs[0x01] = 0x04;  // MODE2: OUTDRV
  g_regs[0xFE] = 0x1E;  // PRE_SCALE: 200 Hz
  for (int ch = 0; ch < 16; ++ch) {
    g_regs[0x06 + 4 * ch + 3] = 0x10;  // LEDn_OFF_H: full off
  }
  g_initialised = true;
}

bool is_node(int fd) {
  const char* node = std::getenv("ADPILOT_I2C_SHIM_NODE");
  struct stat a {
  }, b{};
  return node != nullptr && ::fstat(fd, &a) == 0 && ::stat(node, &b) == 0 && a.st_dev == b.st_dev &&
         a.st_ino == b.st_ino;
}

void log_line(const char* text) {
  const char* path = std::getenv("ADPILOT_I2C_SHIM_LOG");
  if (path == nullptr) {
    return;
  }
  const int fd = ::open(path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
  if (fd >= 0) {
    (void)!::write(fd, text, std::strlen(text));
    ::close(fd);
  }
}

void store(unsigned reg, unsigned char value) {
  if (reg == 0x00) {
    value = static_cast<unsigned char>(value & ~0x80);  // writing RESTART = 1 clears it (§7.3.1)
  }
  g_regs[reg & 0xFF] = value;
}

int smbus(i2c_smbus_ioctl_data* d) {
  char line[256];
  int n = 0;
  if (d->read_write == I2C_SMBUS_WRITE) {
    n = std::snprintf(line, sizeof line, "W %u", static_cast<unsigned>(d->command));
    switch (d->size) {
      case I2C_SMBUS_BYTE:  // the register pointer only
        break;
      case I2C_SMBUS_BYTE_DATA:
        store(d->command, d->data->byte);
        n += std::snprintf(line + n, sizeof line - static_cast<std::size_t>(n), " %u",
                           static_cast<unsigned>(d->data->byte));
        break;
      case I2C_SMBUS_I2C_BLOCK_BROKEN:  // what libi2c's i2c_smbus_write_i2c_block_data sends
      case I2C_SMBUS_I2C_BLOCK_DATA:
        for (unsigned i = 0; i < d->data->block[0] && i < I2C_SMBUS_BLOCK_MAX; ++i) {
          store(d->command + i, d->data->block[i + 1]);  // MODE1.AI is set by the driver
          n += std::snprintf(line + n, sizeof line - static_cast<std::size_t>(n), " %u",
                             static_cast<unsigned>(d->data->block[i + 1]));
        }
        break;
      default:
        log_line("E unsupported SMBus write size\n");
        errno = EOPNOTSUPP;
        return -1;
    }
    std::snprintf(line + n, sizeof line - static_cast<std::size_t>(n), "\n");
    log_line(line);
    return 0;
  }
  switch (d->size) {
    case I2C_SMBUS_BYTE_DATA:
      d->data->byte = g_regs[d->command];
      return 0;
    case I2C_SMBUS_I2C_BLOCK_BROKEN:
    case I2C_SMBUS_I2C_BLOCK_DATA:
      for (unsigned i = 0; i < d->data->block[0] && i < I2C_SMBUS_BLOCK_MAX; ++i) {
        d->data->block[i + 1] = g_regs[(d->command + i) & 0xFF];
      }
      return 0;
    default:
      log_line("E unsupported SMBus read size\n");
      errno = EOPNOTSUPP;
      return -1;
  }
}

}  // namespace

extern "C" int ioctl(int fd, unsigned long request, ...) noexcept {
  va_list ap;
  va_start(ap, request);
  void* arg = va_arg(ap, void*);
  va_end(ap);
  if (!is_node(fd)) {
    static RealIoctl real = reinterpret_cast<RealIoctl>(dlsym(RTLD_NEXT, "ioctl"));
    return real(fd, request, arg);
  }
  if (!g_initialised) {
    power_on();
  }
  switch (request) {
    case I2C_FUNCS:
      // ADPILOT_I2C_SHIM_SMBUS_ONLY=1: an SMBus-only adapter (no plain I2C messages).
      *static_cast<unsigned long*>(arg) =
          (std::getenv("ADPILOT_I2C_SHIM_SMBUS_ONLY") != nullptr ? 0 : I2C_FUNC_I2C) |
          I2C_FUNC_SMBUS_EMUL;
      return 0;
    case I2C_SLAVE:
      return 0;
    case I2C_SMBUS:
      return smbus(static_cast<i2c_smbus_ioctl_data*>(arg));
    default:
      log_line("E unsupported ioctl\n");
      errno = ENOTTY;
      return -1;
  }
}
