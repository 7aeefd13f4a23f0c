// adpilot bench-daemon end to end: about one second per configuration with
// --json; the output must be one well-formed JSON object whose counts agree with each other and
// with the configured run length. No timing assertions: the numbers depend on the machine.
#include <sys/wait.h>

#include <catch2/catch.hpp>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "support/run_command.hpp"

namespace {

using Output = adpilot::test::CommandOutput;

Output run(const std::string& args) {
  return adpilot::test::run_command(std::string(ADPILOT_CLI) + " " + args);
}

// A strict JSON reader (RFC 8259 grammar, no extensions): enough to prove well-formedness and
// to read the values back.
struct Json {
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject } type = Type::kNull;
  bool boolean = false;
  double number = 0.0;
  std::string string;
  std::vector<Json> array;
  std::map<std::string, Json> object;

  const Json& at(const std::string& key) const {
    const auto it = object.find(key);
    if (it == object.end()) {
      FAIL("missing key " << key);
    }
    return it->second;
  }
  double num(const std::string& key) const {
    const Json& v = at(key);
    REQUIRE(v.type == Type::kNumber);
    return v.number;
  }
};

class Reader {
 public:
  explicit Reader(const std::string& text) : s_(text) {}

  bool parse(Json* out) {
    skip();
    if (!value(out)) {
      return false;
    }
    skip();
    return i_ == s_.size();
  }

 private:
  void skip() {
    while (i_ < s_.size() &&
           (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\r' || s_[i_] == '\t')) {
      ++i_;
    }
  }
  bool literal(const char* word) {
    const std::string w(word);
    if (s_.compare(i_, w.size(), w) != 0) {
      return false;
    }
    i_ += w.size();
    return true;
  }
  bool string(std::string* out) {
    if (i_ >= s_.size() || s_[i_] != '"') {
      return false;
    }
    ++i_;
    while (i_ < s_.size() && s_[i_] != '"') {
      const char c = s_[i_++];
      if (static_cast<unsigned char>(c) < 0x20) {
        return false;
      }
      if (c == '\\') {
        if (i_ >= s_.size()) {
          return false;
        }
        const char e = s_[i_++];
        if (e == 'u') {
          if (i_ + 4 > s_.size()) {
            return false;
          }
          for (int k = 0; k < 4; ++k) {
            if (!std::isxdigit(static_cast<unsigned char>(s_[i_ + k]))) {
              return false;
            }
          }
          i_ += 4;
          out->push_back('?');
        } else if (std::string("\"\\/bfnrt").find(e) != std::string::npos) {
          out->push_back(e == 'n' ? '\n' : e);
        } else {
          return false;
        }
      } else {
        out->push_back(c);
      }
    }
    if (i_ >= s_.size()) {
      return false;
    }
    ++i_;
    return true;
  }
  bool number(double* out) {
    const std::size_t start = i_;
    if (i_ < s_.size() && s_[i_] == '-') {
      ++i_;
    }
    const auto digits = [this] {
      const std::size_t d = i_;
      while (i_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[i_]))) {
        ++i_;
      }
      return i_ > d;
    };
    if (!digits()) {
      return false;
    }
    if (i_ < s_.size() && s_[i_] == '.') {
      ++i_;
      if (!digits()) {
        return false;
      }
    }
    if (i_ < s_.size() && (s_[i_] == 'e' || s_[i_] == 'E')) {
      ++i_;
      if (i_ < s_.size() && (s_[i_] == '+' || s_[i_] == '-')) {
        ++i_;
      }
      if (!digits()) {
        return false;
      }
    }
    *out = std::strtod(s_.substr(start, i_ - start).c_str(), nullptr);
    return true;
  }
  bool value(Json* v) {
    if (i_ >= s_.size()) {
      return false;
    }
    const char c = s_[i_];
    if (c == '{') {
      v->type = Json::Type::kObject;
      ++i_;
      skip();
      if (i_ < s_.size() && s_[i_] == '}') {
        ++i_;
        return true;
      }
      for (;;) {
        skip();
        std::string key;
        if (!string(&key)) {
          return false;
        }
        skip();
        if (i_ >= s_.size() || s_[i_] != ':') {
          return false;
        }
        ++i_;
        skip();
        Json member;
        if (!value(&member) || v->object.count(key) != 0) {
          return false;
        }
        v->object.emplace(key, std::move(member));
        skip();
        if (i_ < s_.size() && s_[i_] == ',') {
          ++i_;
          continue;
        }
        if (i_ < s_.size() && s_[i_] == '}') {
          ++i_;
          return true;
        }
        return false;
      }
    }
    if (c == '[') {
      v->type = Json::Type::kArray;
      ++i_;
      skip();
      if (i_ < s_.size() && s_[i_] == ']') {
        ++i_;
        return true;
      }
      for (;;) {
        skip();
        Json element;
        if (!value(&element)) {
          return false;
        }
        v->array.push_back(std::move(element));
        skip();
        if (i_ < s_.size() && s_[i_] == ',') {
          ++i_;
          continue;
        }
        if (i_ < s_.size() && s_[i_] == ']') {
          ++i_;
          return true;
        }
        return false;
      }
    }
    if (c == '"') {
      v->type = Json::Type::kString;
      return string(&v->string);
    }
    if (literal("true") || literal("false")) {
      v->type = Json::Type::kBool;
      v->boolean = s_[i_ - 1] == 'e' && s_[i_ - 2] == 'u';
      return true;
    }
    if (literal("null")) {
      return true;
    }
    v->type = Json::Type::kNumber;
    return number(&v->number);
  }

  const std::string& s_;
  std::size_t i_ = 0;
};

const std::string kConfig = std::string(ADPILOT_SOURCE_DIR) + "/config/sim.yaml";

void check_distribution(const Json& c, const std::string& key, double expected_samples) {
  INFO(key);
  const Json& d = c.at(key);
  const double p50 = d.num("p50_us"), p99 = d.num("p99_us"), max = d.num("max_us");
  CHECK(p50 >= 0.0);
  CHECK(p50 <= p99);
  CHECK(p99 <= max);
  if (expected_samples >= 0.0) {
    CHECK(std::abs(d.num("samples") - expected_samples) <= 2.0);
  }
}

}  // namespace

TEST_CASE("the JSON reader accepts JSON and rejects what is not") {
  Json v;
  CHECK(Reader(R"({"a":[1,-2.5e3,true,null,"x\"y"],"b":{}})").parse(&v));
  CHECK(v.at("a").array.size() == 5);
  CHECK(v.at("a").array[1].number == -2500.0);
  for (const char* bad : {"{", R"({"a":1,})", R"({"a" 1})", "[1 2]", "01x", R"({"a":1}{)",
                          R"({"a":1,"a":2})", "nan"}) {
    Json w;
    INFO(bad);
    CHECK_FALSE(Reader(bad).parse(&w));
  }
}

TEST_CASE("adpilot bench-daemon --json reports every configuration with consistent counts") {
  const double seconds = 1.0;
  const Output o = run("bench-daemon --config " + kConfig + " --seconds 1 --json");
  INFO(o.out);
  REQUIRE(o.status == 0);
  Json top;
  REQUIRE(Reader(o.out).parse(&top));
  REQUIRE(top.type == Json::Type::kObject);
  CHECK(top.at("machine").type == Json::Type::kString);
  CHECK(top.num("seconds_per_case") == seconds);
  const bool fifo = top.at("sched_fifo_permitted").boolean;
  const Json& cases = top.at("cases");
  REQUIRE(cases.type == Json::Type::kArray);
  // 12 Hz on the grid and fix-synchronous, 100 Hz on the grid, × without / with the hog, twice
  // when SCHED_FIFO is permitted.
  REQUIRE(cases.array.size() == (fifo ? 12u : 6u));
  int synchronous = 0;
  int hogged = 0;
  for (const Json& c : cases.array) {
    const double rate = c.num("rate_hz");
    INFO("rate " << rate << " hog " << c.at("cpu_hog").boolean << " " << c.at("policy").string);
    CHECK((rate == 12.0 || rate == 100.0));
    CHECK(c.num("period_s") == Approx(1.0 / rate));
    hogged += c.at("cpu_hog").boolean ? 1 : 0;
    CHECK(c.num("exit_code") == 0);
    // Every grid point of the run is a tick or a skipped (missed) period.
    const double ticks = c.num("ticks");
    CHECK(ticks > 0.0);
    CHECK(ticks + c.num("missed_deadlines") == Approx(seconds * rate).epsilon(0.2));
    // One compute sample per tick; one lateness sample per loop sleep between two ticks (the
    // last one may be cut off by the stop).
    check_distribution(c, "compute", ticks);
    // The compute by stage: one sample per tick each, and no stage of a tick outlasts the tick
    // (the stages lie inside the compute window; the maxima are exact, not binned).
    const Json& stages = c.at("compute_by_stage");
    for (const char* stage : {"read", "estimate", "control", "write", "publish"}) {
      check_distribution(stages, stage, ticks);
      CHECK(stages.at(stage).num("max_us") <= c.at("compute").num("max_us"));
    }
    check_distribution(c, "jitter", -1.0);
    CHECK(c.at("jitter").num("samples") >= ticks - 2.0);
    CHECK(c.at("jitter").num("samples") <= ticks);
    check_distribution(c, "fix_age_at_pca_write", -1.0);
    check_distribution(c, "frame_written_to_pca_write", -1.0);
    CHECK(c.at("fix_age_at_pca_write").num("samples") <= ticks);
    if (c.at("tick_sync").string == "fix") {
      ++synchronous;
      CHECK(rate == 12.0);
      // Every aged tick is a placed one or counted as not placed (start-up until the lock).
      check_distribution(c, "frame_written_to_pca_write_placed", -1.0);
      CHECK(c.at("frame_written_to_pca_write_placed").num("samples") + c.num("ticks_not_placed") ==
            c.at("frame_written_to_pca_write").num("samples"));
      CHECK(c.at("frame_written_to_pca_write_placed").num("samples") > 0.0);
    } else {
      CHECK(c.at("tick_sync").string == "grid");
    }
    // Heap allocations per tick: reported and consistent.
    const double allocations = c.num("allocations");
    CHECK(allocations >= 0.0);
    CHECK(c.num("allocations_per_tick") == Approx(allocations / ticks));
    CHECK(c.num("ticks_allocating") <= ticks);
    CHECK(c.num("max_allocations_in_a_tick") <= allocations);
    // The writer sends 16 position and 100 IMU frames per second; by the last tick the daemon
    // has parsed all that were written before it but the ones still in flight.
    CHECK(c.num("position_frames_written") == Approx(16.0 * c.num("seconds")).margin(4.0));
    CHECK(c.num("imu_frames_written") == Approx(100.0 * c.num("seconds")).margin(12.0));
    const double pos = c.num("position_frames_written_by_last_tick");
    const double imu = c.num("imu_frames_written_by_last_tick");
    CHECK(c.num("fixes") <= pos);
    CHECK(c.num("fixes") >= pos - 2.0);
    CHECK(c.num("imu_samples") <= imu);
    CHECK(c.num("imu_samples") >= imu - 3.0);
    CHECK(c.num("pty_bytes_dropped") == 0.0);
    CHECK(c.num("vm_rss_kb") > 0.0);
    CHECK(c.num("vm_hwm_kb") >= c.num("vm_rss_kb"));
  }
  CHECK(hogged * 2 == static_cast<int>(cases.array.size()));
  CHECK(synchronous * 3 == static_cast<int>(cases.array.size()));
}

TEST_CASE("adpilot bench-daemon --quick runs the 12 Hz configurations without the hog only") {
  const Output o = run("bench-daemon --config " + kConfig + " --quick --seconds 0.5 --json");
  INFO(o.out);
  REQUIRE(o.status == 0);
  Json top;
  REQUIRE(Reader(o.out).parse(&top));
  CHECK(top.num("seconds_per_case") == 0.5);
  const bool fifo = top.at("sched_fifo_permitted").boolean;
  const Json& cases = top.at("cases");
  REQUIRE(cases.type == Json::Type::kArray);
  REQUIRE(cases.array.size() == (fifo ? 4u : 2u));  // grid and fix-sync, per policy
  int synchronous = 0;
  for (const Json& c : cases.array) {
    CHECK(c.num("rate_hz") == 12.0);
    CHECK_FALSE(c.at("cpu_hog").boolean);
    CHECK(c.num("exit_code") == 0);
    CHECK(c.num("ticks") > 0.0);
    synchronous += c.at("tick_sync").string == "fix" ? 1 : 0;
  }
  CHECK(synchronous * 2 == static_cast<int>(cases.array.size()));
}
