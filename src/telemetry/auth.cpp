// HMAC-SHA256 through libsodium, the fleet key file, envelope signing and verification.
#include "adpilot/telemetry/auth.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace adpilot::telemetry {

namespace {

// sodium_init() is idempotent and thread-safe; it picks the fastest SHA-256 implementation.
void ensure_sodium() {
  static const int rc = sodium_init();
  if (rc < 0) {
    throw std::runtime_error("libsodium could not be initialised");
  }
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') {
    return c - '0';
  }
  if (c >= 'a' && c <= 'f') {
    return c - 'a' + 10;
  }
  if (c >= 'A' && c <= 'F') {
    return c - 'A' + 10;
  }
  return -1;
}

std::string octal(unsigned mode) {
  char text[8];
  std::snprintf(text, sizeof text, "%04o", mode & 07777u);
  return text;
}

// The envelope's encoded size (fixed: every field is fixed-size).
std::size_t envelope_size() {
  static const auto n = static_cast<std::size_t>(adpilot::auth_t().getEncodedSize());
  return n;
}

}  // namespace

Mac hmac_sha256(const std::uint8_t* key, std::size_t key_len, const std::uint8_t* part1,
                std::size_t len1, const std::uint8_t* part2, std::size_t len2) noexcept {
  // crypto_auth_hmacsha256_init accepts any key length (keys over 64 bytes are hashed first,
  // RFC 2104 §2) and does not allocate.
  crypto_auth_hmacsha256_state state;
  crypto_auth_hmacsha256_init(&state, key, key_len);
  if (len1 > 0) {
    crypto_auth_hmacsha256_update(&state, part1, len1);
  }
  if (len2 > 0) {
    crypto_auth_hmacsha256_update(&state, part2, len2);
  }
  Mac mac{};
  crypto_auth_hmacsha256_final(&state, mac.data());
  sodium_memzero(&state, sizeof state);
  return mac;
}

bool mac_equal(const std::uint8_t* a, const std::uint8_t* b) noexcept {
  return sodium_memcmp(a, b, kMacBytes) == 0;
}

FleetKey load_key_file(const std::string& path) {
  ensure_sodium();
  auto fail = [&](const std::string& what) {
    throw std::runtime_error("telemetry.auth.key_file '" + path + "': " + what);
  };
  if (path.empty()) {
    fail("empty path; allowed: the path of a 32-byte key file (docs/authentication.md)");
  }
  // O_NOFOLLOW: the file itself, not a link an attacker could redirect; O_NONBLOCK: a FIFO
  // never blocks the start. Checked with fstat on the open descriptor (no check-then-open race).
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  if (fd < 0) {
    fail(std::string("cannot open: ") + std::strerror(errno) +
         "; create it with `openssl rand -hex 32 > FILE && chmod 600 FILE` as its owner");
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    fail(std::string("cannot stat: ") + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode)) {
    fail("not a regular file");
  }
  if ((st.st_mode & 077u) != 0) {
    fail("mode " + octal(st.st_mode) +
         " lets group or others access it; allowed: 0600 or 0400 (chmod 600 FILE)");
  }
  if (st.st_uid != 0 && st.st_uid != ::geteuid()) {
    fail("owned by uid " + std::to_string(st.st_uid) + "; allowed: root (0) or this user (" +
         std::to_string(::geteuid()) + ")");
  }
  std::array<char, 130> buf{};
  ssize_t total = 0;
  for (;;) {
    const ssize_t n = ::read(fd, buf.data() + total, buf.size() - static_cast<std::size_t>(total));
    if (n < 0 && errno == EINTR) {
      continue;
    }
    if (n < 0) {
      fail(std::string("cannot read: ") + std::strerror(errno));
    }
    if (n == 0) {
      break;
    }
    total += n;
    if (static_cast<std::size_t>(total) == buf.size()) {
      fail("too long; allowed: 32 raw bytes or 64 hexadecimal digits");
    }
  }
  FleetKey key{};
  if (total == static_cast<ssize_t>(kKeyBytes)) {
    std::memcpy(key.data(), buf.data(), kKeyBytes);
  } else {
    std::size_t n = static_cast<std::size_t>(total);
    while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r')) {
      --n;
    }
    if (n != 2 * kKeyBytes) {
      fail(std::to_string(total) + " bytes; allowed: 32 raw bytes or 64 hexadecimal digits");
    }
    for (std::size_t i = 0; i < kKeyBytes; ++i) {
      const int hi = hex_value(buf[2 * i]);
      const int lo = hex_value(buf[2 * i + 1]);
      if (hi < 0 || lo < 0) {
        fail("not hexadecimal; allowed: 32 raw bytes or 64 hexadecimal digits");
      }
      key[i] = static_cast<std::uint8_t>(hi * 16 + lo);
    }
  }
  sodium_memzero(buf.data(), buf.size());
  if (std::all_of(key.begin(), key.end(), [](std::uint8_t b) { return b == 0; })) {
    fail("the key is all zeros");
  }
  return key;
}

std::vector<std::uint8_t> sign_envelope(const FleetKey& key, const std::string& channel,
                                        std::int32_t sender_id, std::int64_t counter,
                                        const std::uint8_t* payload, std::size_t payload_size) {
  ensure_sodium();
  if (payload_size == 0 || payload_size > kMaxPayloadBytes) {
    throw std::invalid_argument("auth: payload of " + std::to_string(payload_size) +
                                " bytes; allowed: 1.." + std::to_string(kMaxPayloadBytes));
  }
  adpilot::auth_t e{};
  e.sender_id = sender_id;
  e.counter = counter;
  e.payload_size = static_cast<std::int16_t>(payload_size);
  std::memcpy(e.payload, payload, payload_size);
  std::vector<std::uint8_t> out(envelope_size());
  e.encode(out.data(), 0, static_cast<int>(out.size()));
  const Mac mac =
      hmac_sha256(key.data(), key.size(), reinterpret_cast<const std::uint8_t*>(channel.c_str()),
                  channel.size() + 1,  // with its terminating 0x00
                  out.data(), out.size() - kMacBytes);
  std::memcpy(out.data() + out.size() - kMacBytes, mac.data(), kMacBytes);
  return out;
}

Authenticator::Authenticator(const FleetKey& key, const std::vector<std::int32_t>& sender_ids)
    : key_(key) {
  ensure_sodium();
  if (sender_ids.size() > kMaxSenders) {
    throw std::invalid_argument("telemetry.auth.sender_ids: " + std::to_string(sender_ids.size()) +
                                " ids; allowed: at most " + std::to_string(kMaxSenders));
  }
  for (const std::int32_t id : sender_ids) {
    for (std::size_t i = 0; i < sender_count_; ++i) {
      if (senders_[i].id == id) {
        throw std::invalid_argument("telemetry.auth.sender_ids: " + std::to_string(id) +
                                    " is listed twice");
      }
    }
    senders_[sender_count_++].id = id;
  }
}

AuthVerdict Authenticator::verify(const char* channel, const std::uint8_t* data, std::size_t size,
                                  const adpilot::auth_t& e) noexcept {
  if (size != envelope_size() || e.payload_size < 1 ||
      e.payload_size > static_cast<std::int16_t>(kMaxPayloadBytes)) {
    return AuthVerdict::kMalformed;
  }
  for (std::size_t i = static_cast<std::size_t>(e.payload_size); i < kMaxPayloadBytes; ++i) {
    if (e.payload[i] != 0) {
      return AuthVerdict::kMalformed;
    }
  }
  Sender* sender = nullptr;
  for (std::size_t i = 0; i < sender_count_; ++i) {
    if (senders_[i].id == e.sender_id) {
      sender = &senders_[i];
    }
  }
  if (sender == nullptr) {
    return AuthVerdict::kUnknownSender;
  }
  const Mac mac =
      hmac_sha256(key_.data(), key_.size(), reinterpret_cast<const std::uint8_t*>(channel),
                  std::strlen(channel) + 1, data, size - kMacBytes);
  if (!mac_equal(mac.data(), e.mac)) {
    return AuthVerdict::kBadMac;
  }
  // Only after the MAC: an attacker cannot advance a sender's counter.
  if (sender->seen && e.counter <= sender->last_counter) {
    return AuthVerdict::kReplay;
  }
  sender->seen = true;
  sender->last_counter = e.counter;
  return AuthVerdict::kOk;
}

}  // namespace adpilot::telemetry
