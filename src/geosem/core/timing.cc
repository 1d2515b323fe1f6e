#include "geosem/core/timing.h"

#include <ctime>

#include <algorithm>
#include <cstdio>

namespace geosem {

Timers& Timers::Global() {
  static Timers t;
  return t;
}

void Timers::Add(const std::string& name, double ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  samples_[name].push_back(ms);
}

std::vector<double> Timers::Samples(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = samples_.find(name);
  return it == samples_.end() ? std::vector<double>{} : it->second;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
  return m;
}

std::map<std::string, TimerStats> Timers::Summary() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, TimerStats> out;
  for (const auto& [name, s] : samples_) {
    TimerStats st;
    st.count = s.size();
    for (double v : s) st.total_ms += v;
    if (!s.empty()) {
      st.mean_ms = st.total_ms / s.size();
      st.median_ms = Median(s);
      st.min_ms = *std::min_element(s.begin(), s.end());
      st.max_ms = *std::max_element(s.begin(), s.end());
    }
    out[name] = st;
  }
  return out;
}

std::string Timers::SummaryText() const {
  std::string out;
  char buf[256];
  for (const auto& [name, st] : Summary()) {
    std::snprintf(buf, sizeof(buf), "%-32s n=%-6zu median %9.2f ms  mean %9.2f ms  total %10.1f ms\n",
                  name.c_str(), st.count, st.median_ms, st.mean_ms, st.total_ms);
    out += buf;
  }
  return out;
}

void Timers::Clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  samples_.clear();
}

std::string UtcNowIso8601() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace geosem
