#pragma once
// Whole numbers read from JSON that a user or a damaged file may have written. nlohmann's
// get<int>() on 1e89 or -3 into an unsigned field is a plain C++ cast: undefined behaviour
// for floats out of range, a silent wrap for integers. These refuse both with a message.
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <nlohmann/json.hpp>

namespace geosem::io {

// v as an integer of type T. Throws std::out_of_range naming `what` when v is not a number
// with an integral value that T can hold (so 3.0 is 3, 3.5 and 1e89 are refused).
template <typename T>
T JsonInteger(const nlohmann::json& v, const std::string& what) {
  static_assert(std::is_integral_v<T>, "JsonInteger reads integers");
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())) return static_cast<T>(u);
  } else if (v.is_number_integer()) {
    const auto i = v.get<std::int64_t>();
    if ((std::is_signed_v<T> || i >= 0) &&
        (!std::is_signed_v<T> || i >= static_cast<std::int64_t>(std::numeric_limits<T>::min())) &&
        (i < 0 || static_cast<std::uint64_t>(i) <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())))
      return static_cast<T>(i);
  } else if (v.is_number_float()) {
    const double d = v.get<double>();
    // 2^64 and 2^63 are exact doubles; compare against them, not against max() (which rounds up).
    const double hi = std::ldexp(1.0, std::numeric_limits<T>::digits);
    const double lo = std::is_signed_v<T> ? -hi : 0.0;
    if (std::isfinite(d) && d == std::floor(d) && d >= lo && d < hi) return static_cast<T>(d);
  } else {
    throw std::out_of_range(what + " is not a number");
  }
  throw std::out_of_range(what + " = " + v.dump() + " is not a whole number in range");
}

}  // namespace geosem::io
