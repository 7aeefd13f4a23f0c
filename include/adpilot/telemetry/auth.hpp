// Message authentication for inbound LCM traffic (docs/authentication.md): HMAC-SHA256
// (RFC 2104 over SHA-256 of FIPS 180-4, as RFC 4231 tests it) computed by libsodium, a per-fleet
// key read from a file that only its owner can read, and a per-sender counter table against
// replay. The envelope is auth_t (src/telemetry/lcm/auth_t.lcm); the MAC covers
//   channel name || 0x00 || LCM encoding of the auth_t without its last kMacBytes (the mac).
// Verification is allocation-free and runs on the telemetry thread, before a message reaches
// the real-time loop's rings.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/auth_t.hpp"
#include "adpilot/telemetry/config.hpp"

namespace adpilot::telemetry {

inline constexpr std::size_t kMacBytes = 32;
inline constexpr std::size_t kKeyBytes = 32;
inline constexpr std::size_t kMaxPayloadBytes = 256;  // auth_t::MAX_PAYLOAD
inline constexpr std::size_t kMaxSenders = 16;        // AuthConfig::sender_ids

using Mac = std::array<std::uint8_t, kMacBytes>;
using FleetKey = std::array<std::uint8_t, kKeyBytes>;

// HMAC-SHA256 of the concatenation part1 || part2 (either may be empty) under a key of any
// length (RFC 2104 §2: longer keys are hashed first). Real-time safe: no allocation.
Mac hmac_sha256(const std::uint8_t* key, std::size_t key_len, const std::uint8_t* part1,
                std::size_t len1, const std::uint8_t* part2 = nullptr,
                std::size_t len2 = 0) noexcept;
// Constant-time comparison of two MACs (sodium_memcmp).
bool mac_equal(const std::uint8_t* a, const std::uint8_t* b) noexcept;

// Reads a fleet key file: exactly 32 raw bytes, or 64 hexadecimal digits (optionally followed by
// a newline), e.g. from `openssl rand -hex 32`. Refuses (std::runtime_error naming the path and
// the fix) a missing or unreadable file, one that is not a regular file, one with any group or
// world permission bit (mode & 077), one owned by a user other than root or the caller, and any
// other content.
FleetKey load_key_file(const std::string& path);

// Encodes `payload` (a complete LCM encoding, fingerprint first) into a signed auth_t for
// `channel`. Returns the encoded envelope (auth_t::getEncodedSize() bytes). Throws
// std::invalid_argument when the payload is empty or longer than kMaxPayloadBytes. Setup /
// sender side: allocates.
std::vector<std::uint8_t> sign_envelope(const FleetKey& key, const std::string& channel,
                                        std::int32_t sender_id, std::int64_t counter,
                                        const std::uint8_t* payload, std::size_t payload_size);

// Same, for a message object: encodes it first.
template <class T>
std::vector<std::uint8_t> sign_message(const FleetKey& key, const std::string& channel,
                                       std::int32_t sender_id, std::int64_t counter,
                                       const T& message) {
  std::vector<std::uint8_t> inner(static_cast<std::size_t>(message.getEncodedSize()));
  message.encode(inner.data(), 0, static_cast<int>(inner.size()));
  return sign_envelope(key, channel, sender_id, counter, inner.data(), inner.size());
}

enum class AuthVerdict : std::uint8_t {
  kOk,
  kMalformed,      // wrong size, payload_size out of range, non-zero padding
  kUnknownSender,  // sender_id not in AuthConfig::sender_ids
  kBadMac,         // wrong key, altered bytes, truncated or zeroed MAC
  kReplay,         // counter not greater than the last accepted one of this sender
};

// The verifying side: the key and a fixed table of the configured senders' last counters. One
// thread (the telemetry thread) calls verify().
class Authenticator {
 public:
  // Throws std::invalid_argument for more than kMaxSenders ids or a duplicate.
  Authenticator(const FleetKey& key, const std::vector<std::int32_t>& sender_ids);

  // `data`/`size`: the envelope exactly as received (size must be the auth_t encoded size);
  // `envelope`: its decoding. On kOk the sender's counter advances to envelope.counter.
  // Real-time safe.
  AuthVerdict verify(const char* channel, const std::uint8_t* data, std::size_t size,
                     const adpilot::auth_t& envelope) noexcept;

 private:
  struct Sender {
    std::int32_t id = 0;
    bool seen = false;
    std::int64_t last_counter = 0;
  };
  FleetKey key_{};
  std::array<Sender, kMaxSenders> senders_{};
  std::size_t sender_count_ = 0;
};

}  // namespace adpilot::telemetry
