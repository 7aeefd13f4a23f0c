// adpilot gps: bench tool for the Marvelmind hedgehog — decode the live stream of a serial device
// (read-only: it never writes to the port) or a recorded capture, print every sample, and report
// the parser's and the port's counters on stderr at the end.
#include <atomic>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/drivers/marvelmind.hpp"
#include "adpilot/hal/linux/serial_port.hpp"
#include "adpilot/json.hpp"
#include "adpilot/stop_signal.hpp"

namespace adpilot::cli {
namespace {

namespace mm = drivers::marvelmind;

std::string num3(const std::array<double, 3>& v) {
  return json::array(std::vector<double>(v.begin(), v.end()));
}

// Prints each sample as one JSON object per line, or as a short human-readable line.
class Printer final : public mm::Sink {
 public:
  // Prints at most `limit` samples (0 = no limit).
  Printer(bool as_json, std::uint64_t limit) : json_(as_json), limit_(limit) {}
  bool full() const { return limit_ > 0 && samples_ >= limit_; }

  void on_position(const mm::PositionSample& s) override {
    if (json_) {
      json::Object o;
      o.str("type", "position").num("code", s.code).num("address", s.address);
      o.num("x", s.x_m).num("y", s.y_m).num("z", s.z_m).boolean("valid", s.valid);
      o.num("flags", s.flags).boolean("other_hedgehog", s.other_hedgehog);
      o.num("device_time_us", static_cast<double>(s.device_time_us));
      o.boolean("device_time_is_unix", s.device_time_is_unix);
      o.num("latency_ms", s.latency_ms);
      o.num("receive_utime_us", static_cast<double>(s.receive_utime_us));
      if (s.pair_orientation_rad) {
        o.num("pair_orientation_rad", *s.pair_orientation_rad);
      }
      if (s.velocity_mps) {
        o.raw("velocity_mps", num3(*s.velocity_mps));
      }
      line(o.done());
    } else {
      char buf[200];
      std::snprintf(buf, sizeof buf, "position 0x%04x addr %3u  x %8.3f  y %8.3f  z %7.3f m  %s",
                    s.code, s.address, s.x_m, s.y_m, s.z_m,
                    s.valid ? "valid" : "NOT VALID (not a fix)");
      line(buf);
    }
  }
  void on_imu_raw(const mm::ImuRawSample& s) override {
    if (json_) {
      json::Object o;
      o.str("type", "imu_raw").num("code", s.code).num("address", s.address);
      o.raw("accel_mps2", num3(s.accel_mps2)).raw("gyro_radps", num3(s.gyro_radps));
      o.raw("magnetic_uT", num3(s.magnetic_uT));
      o.boolean("accel_valid", s.accel_valid).boolean("gyro_valid", s.gyro_valid);
      o.boolean("compass_valid", s.compass_valid);
      o.num("device_time_us", static_cast<double>(s.device_time_us));
      line(o.done());
    } else {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "imu_raw  0x%04x addr %3u  acc %7.3f %7.3f %7.3f m/s2  gyro %7.4f %7.4f %7.4f "
                    "rad/s",
                    s.code, s.address, s.accel_mps2[0], s.accel_mps2[1], s.accel_mps2[2],
                    s.gyro_radps[0], s.gyro_radps[1], s.gyro_radps[2]);
      line(buf);
    }
  }
  void on_imu_fused(const mm::ImuFusedSample& s) override {
    if (json_) {
      json::Object o;
      o.str("type", "imu_fused").num("code", s.code).num("address", s.address);
      o.raw("position_m", num3(s.position_m));
      o.raw("quaternion_wxyz",
            json::array(std::vector<double>(s.quaternion_wxyz.begin(), s.quaternion_wxyz.end())));
      o.raw("velocity_mps", num3(s.velocity_mps)).raw("accel_mps2", num3(s.accel_mps2));
      o.boolean("position_valid", s.position_valid).boolean("quaternion_valid", s.quaternion_valid);
      o.boolean("velocity_valid", s.velocity_valid).boolean("accel_valid", s.accel_valid);
      o.num("device_time_us", static_cast<double>(s.device_time_us));
      line(o.done());
    } else {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "imu_fused 0x%04x addr %3u  pos %8.3f %8.3f %7.3f m  q %6.3f %6.3f %6.3f %6.3f",
                    s.code, s.address, s.position_m[0], s.position_m[1], s.position_m[2],
                    s.quaternion_wxyz[0], s.quaternion_wxyz[1], s.quaternion_wxyz[2],
                    s.quaternion_wxyz[3]);
      line(buf);
    }
  }
  void on_distances(const mm::DistancesSample& s) override {
    if (json_) {
      std::string items = "[";
      for (std::size_t i = 0; i < s.items.size(); ++i) {
        json::Object it;
        it.num("beacon", s.items[i].beacon_address).num("distance_m", s.items[i].distance_m);
        it.boolean("valid", s.items[i].valid);
        items += (i ? "," : "") + it.done();
      }
      json::Object o;
      o.str("type", "distances").num("code", s.code).num("address", s.address);
      o.raw("items", items + "]").num("latency_ms", s.latency_ms);
      o.num("device_time_us", static_cast<double>(s.device_time_us));
      line(o.done());
    } else {
      std::string text = "distances 0x" + hex4(s.code) + " addr " + std::to_string(s.address);
      for (const auto& it : s.items) {
        if (it.beacon_address != 0) {
          char buf[48];
          std::snprintf(buf, sizeof buf, "  b%u %.3f m%s", it.beacon_address, it.distance_m,
                        it.valid ? "" : " (n/a)");
          text += buf;
        }
      }
      line(text);
    }
  }
  void on_beacons(const mm::BeaconsSample& s) override {
    std::string list = "[";
    std::string text = "beacons  0x" + hex4(s.code);
    for (std::size_t i = 0; i < s.count; ++i) {
      const auto& b = s.beacons[i];
      json::Object e;
      e.num("address", b.address).num("x", b.x_m).num("y", b.y_m).num("z", b.z_m);
      e.boolean("valid", b.valid);
      list += (i ? "," : "") + e.done();
      char buf[80];
      std::snprintf(buf, sizeof buf, "  b%u (%.3f, %.3f, %.3f)", b.address, b.x_m, b.y_m, b.z_m);
      text += buf;
    }
    if (json_) {
      json::Object o;
      // A beacon map is not from one hedgehog: address 0; each beacon carries its own.
      o.str("type", "beacons").num("code", s.code).num("address", 0).raw("beacons", list + "]");
      line(o.done());
    } else {
      line(text);
    }
  }
  void on_telemetry(const mm::TelemetrySample& s) override {
    json::Object o;
    o.str("type", "telemetry").num("code", s.code).num("address", s.address);
    o.num("battery_v", s.battery_v).num("rssi_dbm", s.rssi_dbm);
    line(json_ ? o.done() : "telemetry " + o.done());
  }
  void on_quality(const mm::QualitySample& s) override {
    json::Object o;
    o.str("type", "quality").num("code", s.code).num("address", s.address);
    o.num("quality_percent", s.quality_percent).num("geofence_zone", s.geofence_zone);
    line(json_ ? o.done() : "quality   " + o.done());
  }

  std::uint64_t samples() const { return samples_; }

 private:
  static std::string hex4(unsigned v) {
    char b[8];
    std::snprintf(b, sizeof b, "%04x", v);
    return b;
  }
  void line(const std::string& text) {
    if (full()) {
      return;
    }
    ++samples_;
    std::fputs(text.c_str(), stdout);
    std::fputc('\n', stdout);
  }

  bool json_;
  std::uint64_t limit_;
  std::uint64_t samples_ = 0;
};

std::string counters_text(const mm::ParserCounters& c, bool as_json) {
  const std::pair<const char*, std::uint64_t> fields[] = {
      {"bytes_in", c.bytes_in},
      {"bytes_in_frames", c.bytes_in_frames},
      {"bytes_skipped", c.bytes_skipped},
      {"frames_ok", c.frames_ok},
      {"frames_ignored", c.frames_ignored},
      {"header_errors", c.header_errors},
      {"length_errors", c.length_errors},
      {"crc_errors", c.crc_errors},
      {"timeouts", c.timeouts},
      {"unknown_codes", c.unknown_codes},
      {"malformed", c.malformed},
      {"filtered", c.filtered},
      {"invalid_positions", c.invalid_positions},
      {"positions", c.positions},
      {"imu_raw", c.imu_raw},
      {"imu_fused", c.imu_fused},
      {"distances", c.distances},
      {"beacons", c.beacons},
      {"telemetry", c.telemetry},
      {"quality", c.quality},
  };
  json::Object o;
  std::string text = "counters:";
  for (const auto& f : fields) {
    o.num(f.first, static_cast<double>(f.second));
    text += std::string(" ") + f.first + "=" + std::to_string(f.second);
  }
  return as_json ? o.done() : text;
}

// The command line: a device or a capture file, the sample filters, the limits and the format.
ArgParser gps_parser() {
  ArgParser p("adpilot gps", "(--device PATH | --file CAPTURE) [options]",
              "Decodes the Marvelmind hedgehog stream (positions, raw and fused IMU, distances, "
              "beacons) from a serial device or a capture file and prints every sample; counters "
              "go to stderr at the end. The device is opened read-only: the tool never writes to "
              "it (any request stops Marvelmind streaming for 5 s). Stop with Ctrl-C.");
  p.add_option(
      "--device", "PATH",
      "serial device, preferably /dev/serial/by-id/usb-Marvelmind...-if00 (group dialout)");
  p.add_option("--file", "CAPTURE", "decode a recorded byte capture instead of a device");
  p.add_option("--baud", "N", "line rate for a UART connection (default 115200; USB ignores it)");
  p.add_option("--address", "A", "only samples from hedgehog address A (1..254)");
  p.add_flag("--drop-other", "drop positions flagged 'data for another hedgehog'");
  p.add_option("--duration", "S", "stop after S seconds (device only; default: until Ctrl-C)");
  p.add_option("--count", "N", "stop after N samples");
  p.add_option("--record", "FILE", "also append the raw bytes read from the device to FILE");
  p.add_flag("--json",
             "one JSON object per sample on stdout: type (position, imu_raw, imu_fused, "
             "distances, beacons, telemetry, quality), code, address (0 for beacons), and for "
             "positions x, y, z in metres and valid; counters as JSON on stderr");
  return p;
}

// What the command line asks for, validated; nothing is opened yet.
struct GpsSettings {
  std::optional<std::string> device, file;  // exactly one of them
  bool as_json = false;
  mm::ParserConfig config;
  long max_samples = -1;     // -1: no --count
  double duration_s = -1.0;  // -1: no --duration
  hal::linux_::SerialPortConfig port_config;
  std::optional<std::string> record;  // --record FILE (device only)
};

// Reads and checks the options in the order the errors are reported.
GpsSettings read_settings(const ArgParser& p) {
  GpsSettings s;
  s.device = p.value("--device");
  s.file = p.value("--file");
  if (s.device.has_value() == s.file.has_value()) {
    throw UsageError("give exactly one of --device PATH or --file CAPTURE");
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals().front() + "'");
  }
  s.as_json = p.has("--json");
  if (const auto a = p.value("--address")) {
    const long addr = parse_long("--address", *a);
    if (addr < 1 || addr > 254) {
      throw UsageError("--address: " + *a + " is not a hedgehog address 1..254");
    }
    s.config.hedgehog_address = static_cast<std::uint8_t>(addr);
  }
  s.config.drop_other_hedgehog = p.has("--drop-other");
  if (const auto c = p.value("--count")) {
    s.max_samples = parse_long("--count", *c);
    if (s.max_samples < 1) {
      throw UsageError("--count must be >= 1");
    }
  }
  if (const auto d = p.value("--duration")) {
    s.duration_s = parse_double("--duration", *d);
    if (s.duration_s <= 0.0) {
      throw UsageError("--duration must be > 0 seconds");
    }
  }
  if (const auto b = p.value("--baud")) {
    const long baud = parse_long("--baud", *b);
    if (baud <= 0 || !hal::linux_::baud_supported(static_cast<std::uint32_t>(baud))) {
      throw UsageError("--baud: unsupported rate " + *b);
    }
    s.port_config.baud = static_cast<std::uint32_t>(baud);
  }
  if (const auto r = p.value("--record")) {
    if (!s.device) {
      throw UsageError("--record needs --device");
    }
    s.record = *r;
  }
  return s;
}

using RecordFile = std::unique_ptr<std::FILE, int (*)(std::FILE*)>;

// The --record file, opened for appending (a null file without --record).
RecordFile open_record(const GpsSettings& s) {
  std::FILE* record = nullptr;
  if (s.record) {
    record = std::fopen(s.record->c_str(), "ab");
    if (record == nullptr) {
      throw std::runtime_error("cannot open --record file '" + *s.record +
                               "': " + std::strerror(errno));
    }
  }
  return RecordFile(record, [](std::FILE* f) { return f != nullptr ? std::fclose(f) : 0; });
}

// The byte source: the capture file, or the serial port (then also returned in *port for its
// counters).
std::unique_ptr<hal::ByteStream> open_stream(GpsSettings& s, hal::linux_::SerialPort** port) {
  if (s.file) {
    return std::make_unique<hal::linux_::FileByteStream>(*s.file);
  }
  s.port_config.device_path = *s.device;
  auto serial = std::make_unique<hal::linux_::SerialPort>(s.port_config);  // throws clear errors
  *port = serial.get();
  std::cerr << "adpilot gps: reading " << *s.device << " (read-only; Ctrl-C to stop)\n";
  return serial;
}

// Reads and decodes until a stop signal, --duration, --count, the end of a capture or a read
// error; returns 1 after a read error, else 0. A device that disconnects is waited for.
int decode_stream(const GpsSettings& s, hal::ByteStream& stream, std::FILE* record,
                  mm::Parser& parser, Printer& printer) {
  std::vector<std::uint8_t> buf(4096);
  const std::int64_t start_us = hal::linux_::monotonic_now_us();
  bool disconnected = false;
  while (!stop_requested()) {
    const std::int64_t now_us = hal::linux_::monotonic_now_us();
    if (s.duration_s > 0 && now_us - start_us > static_cast<std::int64_t>(s.duration_s * 1e6)) {
      break;
    }
    if (printer.full()) {
      break;
    }
    const auto r = stream.read(buf.data(), buf.size(), 100);
    if (r.status == hal::ReadStatus::kData) {
      if (disconnected) {
        std::cerr << "adpilot gps: device is back\n";
        disconnected = false;
      }
      if (record != nullptr) {
        std::fwrite(buf.data(), 1, r.bytes, record);
      }
      // A capture has no receive times: 0 for all, so no frame timeout applies.
      parser.feed(buf.data(), r.bytes, s.file ? 0 : hal::linux_::monotonic_now_us(), printer);
      std::fflush(stdout);
    } else if (r.status == hal::ReadStatus::kEndOfStream) {
      parser.finish(printer);  // frames queued behind a false candidate at the very end
      break;
    } else if (r.status == hal::ReadStatus::kDisconnected) {
      if (!disconnected) {
        std::cerr << "adpilot gps: " << *s.device << " disconnected ("
                  << std::strerror(r.error_number) << "); waiting for it to come back\n";
        disconnected = true;
        parser.discard_partial();
      }
    } else if (r.status == hal::ReadStatus::kError) {
      std::cerr << "adpilot gps: read error: " << std::strerror(r.error_number) << "\n";
      return 1;
    }
  }
  return 0;
}

// The parser's and the port's counters on stderr; the exit status: `status`, or 1 when not one
// frame was decoded (with a hint at the usual cause).
int report(const mm::Parser& parser, const hal::linux_::SerialPort* port, bool as_json,
           int status) {
  std::cerr << counters_text(parser.counters(), as_json) << "\n";
  if (port != nullptr) {
    const auto& c = port->counters();
    std::cerr << "serial: bytes_read=" << c.bytes_read << " disconnects=" << c.disconnects
              << " reopens=" << c.reopens << " reopen_attempts=" << c.reopen_attempts
              << " errors=" << c.errors << "\n";
  }
  if (parser.counters().frames_ok == 0) {
    std::cerr << "adpilot gps: no Marvelmind frame decoded (is the protocol set to Marvelmind "
                 "rather than NMEA, and are the outputs enabled in the Dashboard?)\n";
    return status != 0 ? status : 1;
  }
  return status;
}

// adpilot gps: opens the --record file and the byte source, decodes until done, reports.
int run_gps(const std::vector<std::string>& args) {
  ArgParser p = gps_parser();
  if (!p.parse(args)) {
    return 0;
  }
  GpsSettings s = read_settings(p);
  const RecordFile record = open_record(s);

  mm::Parser parser(s.config);
  Printer printer(s.as_json, s.max_samples > 0 ? static_cast<std::uint64_t>(s.max_samples) : 0);
  hal::linux_::SerialPort* port = nullptr;
  const std::unique_ptr<hal::ByteStream> stream = open_stream(s, &port);

  install_stop_signals();
  const int status = decode_stream(s, *stream, record.get(), parser, printer);
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  return report(parser, port, s.as_json, status);
}

const Registration kReg{"gps", "decode the Marvelmind GPS/IMU stream (device or capture)",
                        &run_gps};

}  // namespace
}  // namespace adpilot::cli
