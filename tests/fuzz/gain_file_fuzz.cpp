// libFuzzer target: the gain-file loader (GainStore::load_text, the parser behind load()).
// Input byte 0 picks the mode and the store's configuration; the rest is the file:
//  - bit 0 clear: the rest is the whole file, checksum line included (covers the header,
//    version and checksum checks; random bytes rarely get past the CRC);
//  - bit 0 set: the rest is the body and the harness appends the correct "crc32=0x........"
//    line, so every input reaches the body parser. This "CRC bypass" lives in the harness, not
//    in the loader: production code has no switch that skips the checksum.
//  - bits 1-2: one of four (speed bin edges, gain size) configurations, as the daemon makes
//    them (3 bins of 4 gains for state feedback, 2 bins of 6 for output feedback, ...).
// Properties checked on every input, besides ASan/UBSan:
//  - the status is kLoaded or kRejected (never kMissing: there is no file), the message names
//    the path, and a rejected file leaves every bin at K0;
//  - a loaded table has finite gains of the configured size, its learned_bins count is right,
//    and it survives serialize() -> load_text() unchanged, bit for bit (the writer and the
//    reader agree on everything the reader accepts), within max_file_size();
//  - the other way round: the input's first bytes read as doubles, when all finite, are a gain
//    the writer must be able to save and read back bit for bit (the reader accepts everything
//    the writer writes).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "adpilot/runtime/gain_store.hpp"
#include "fuzz_support.hpp"

namespace {

using adpilot::runtime::GainLoadResult;
using adpilot::runtime::GainStore;

struct Shape {
  std::vector<double> edges;
  std::vector<double> k0;
};

const Shape& shape(unsigned index) {
  static const Shape shapes[4] = {
      {{0.0, 0.5, 1.0, 1.5}, {1.0, 2.0, 3.0, 4.0}},                      // the tests' store
      {{0.0, 0.4, 1.0}, {0.5, 0.0, 2.0002, 0.7, -0.1, 0.25}},            // output feedback
      {{0.0, 0.4, 1.0, 1.6}, {0.7465, 0.0455, 0.9484, 0.1211}},          // the car's 3 bins
      {{-1.0, 1e-300, 3.0}, {1e300, -1e-300, 4.9406564584124654e-324}},  // awkward numbers
  };
  return shapes[index % 4];
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

void check_result(const GainStore& store, const GainLoadResult& r) {
  ADPILOT_FUZZ_REQUIRE(r.status != GainLoadResult::Status::kMissing);
  ADPILOT_FUZZ_REQUIRE(r.message.rfind(store.path() + ": ", 0) == 0);
  int learned = 0;
  for (std::size_t b = 0; b < store.bin_count(); ++b) {
    const std::vector<double>& k = store.gain_for_bin(b);
    ADPILOT_FUZZ_REQUIRE(k.size() == store.gain_size());
    for (const double v : k) {
      ADPILOT_FUZZ_REQUIRE(std::isfinite(v));
    }
    if (store.is_learned(b)) {
      ++learned;
    } else {
      ADPILOT_FUZZ_REQUIRE(same_bits(k, store.k0()));
    }
  }
  if (r.status == GainLoadResult::Status::kRejected) {
    ADPILOT_FUZZ_REQUIRE(learned == 0 && r.learned_bins == 0);
  } else {
    ADPILOT_FUZZ_REQUIRE(learned == r.learned_bins);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) {
    return 0;
  }
  const bool append_crc = (data[0] & 1U) != 0;
  const Shape& s = shape((data[0] >> 1) & 3U);
  std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  if (append_crc) {
    char line[32];
    std::snprintf(line, sizeof line, "crc32=0x%08x\n",
                  adpilot::runtime::crc32(text.data(), text.size()));
    text += line;
  }

  // Writer -> reader: any finite gain set_learned() takes must come back from the file.
  if (size - 1 >= s.k0.size() * sizeof(double)) {
    std::vector<double> k(s.k0.size());
    std::memcpy(k.data(), data + 1, k.size() * sizeof(double));
    GainStore written("fuzz-gains.txt", s.edges, s.k0);
    if (written.set_learned(0, k.data(), k.size())) {
      GainStore read("fuzz-gains.txt", s.edges, s.k0);
      const GainLoadResult back = read.load_text(written.serialize());
      ADPILOT_FUZZ_REQUIRE(back.status == GainLoadResult::Status::kLoaded);
      ADPILOT_FUZZ_REQUIRE(same_bits(read.gain_for_bin(0), k));
    }
  }

  GainStore store("fuzz-gains.txt", s.edges, s.k0);
  const GainLoadResult r = store.load_text(text);
  check_result(store, r);
  if (r.status != GainLoadResult::Status::kLoaded) {
    return 0;
  }
  const std::string written = store.serialize();
  ADPILOT_FUZZ_REQUIRE(written.size() <= store.max_file_size());
  GainStore again("fuzz-gains.txt", s.edges, s.k0);
  const GainLoadResult r2 = again.load_text(written);
  ADPILOT_FUZZ_REQUIRE(r2.status == GainLoadResult::Status::kLoaded);
  ADPILOT_FUZZ_REQUIRE(r2.learned_bins == r.learned_bins);
  for (std::size_t b = 0; b < store.bin_count(); ++b) {
    ADPILOT_FUZZ_REQUIRE(again.is_learned(b) == store.is_learned(b));
    ADPILOT_FUZZ_REQUIRE(same_bits(again.gain_for_bin(b), store.gain_for_bin(b)));
  }
  ADPILOT_FUZZ_REQUIRE(again.serialize() == written);
  return 0;
}
