// A fixed-capacity text buffer for the controller's messages (pure layer: no stdio, no
// allocation). Text that does not fit is cut; the buffer stays NUL-terminated.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>

namespace adpilot::control {

template <std::size_t N>
class TextBuffer {
 public:
  TextBuffer() noexcept { clear(); }
  void clear() noexcept {
    size_ = 0;
    data_[0] = '\0';
  }
  const char* c_str() const noexcept { return data_.data(); }

  TextBuffer& text(const char* s) noexcept {
    for (; s != nullptr && *s != '\0'; ++s) {
      put(*s);
    }
    return *this;
  }
  TextBuffer& integer(long v) noexcept {
    if (v < 0) {
      put('-');
    }
    unsigned long u = v < 0 ? 0UL - static_cast<unsigned long>(v) : static_cast<unsigned long>(v);
    char digits[24];
    int n = 0;
    do {
      digits[n++] = static_cast<char>('0' + u % 10);
      u /= 10;
    } while (u != 0);
    while (n > 0) {
      put(digits[--n]);
    }
    return *this;
  }
  // Three significant digits, as printf's %.3g writes them (fixed notation for exponents
  // −4 … 2, else d.dde±XX; trailing zeros dropped).
  TextBuffer& number(double v) noexcept {
    if (std::isnan(v)) {
      return text("nan");
    }
    if (v < 0.0 || (v == 0.0 && std::signbit(v))) {
      put('-');
      v = -v;
    }
    if (std::isinf(v)) {
      return text("inf");
    }
    if (v == 0.0) {
      return text("0");
    }
    // v / 10^p without the power underflowing (subnormal v).
    const auto scaled = [v](int p) {
      return p < -300 ? v * 1e300 / std::pow(10.0, p + 300) : v / std::pow(10.0, p);
    };
    int e = static_cast<int>(std::floor(std::log10(v)));
    long m = std::lround(scaled(e - 2));  // 100 … 999 (1000 after rounding up)
    if (m >= 1000) {
      m /= 10;
      ++e;
    } else if (m < 100) {  // log10 rounded below the true exponent
      m = std::lround(scaled(e - 3));
      --e;
      if (m >= 1000) {
        m /= 10;
        ++e;
      }
    }
    const char d[3] = {static_cast<char>('0' + m / 100), static_cast<char>('0' + m / 10 % 10),
                       static_cast<char>('0' + m % 10)};
    int last = 2;  // the last digit to print (trailing zeros dropped)
    while (last > 0 && d[last] == '0') {
      --last;
    }
    if (e >= -4 && e <= 2) {
      if (e < 0) {
        text("0.");
        for (int i = 0; i < -e - 1; ++i) {
          put('0');
        }
        for (int i = 0; i <= last; ++i) {
          put(d[i]);
        }
        return *this;
      }
      for (int i = 0; i <= e; ++i) {
        put(d[i]);
      }
      if (last > e) {
        put('.');
        for (int i = e + 1; i <= last; ++i) {
          put(d[i]);
        }
      }
      return *this;
    }
    put(d[0]);
    if (last > 0) {
      put('.');
      for (int i = 1; i <= last; ++i) {
        put(d[i]);
      }
    }
    put('e');
    put(e < 0 ? '-' : '+');
    const int ae = e < 0 ? -e : e;
    if (ae < 10) {
      put('0');
    }
    return integer(ae);
  }

 private:
  void put(char c) noexcept {
    if (size_ + 1 < N) {
      data_[size_++] = c;
      data_[size_] = '\0';
    }
  }
  std::array<char, N> data_{};
  std::size_t size_ = 0;
};

}  // namespace adpilot::control
