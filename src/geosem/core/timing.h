// Named timers: a process-wide registry of named durations (milliseconds), thread safe.
//
//   { ScopedTimer t("stereo/sgbm"); ... }       // records one sample under "stereo/sgbm"
//   Timers::Global().Summary()                  // count, total, mean, median per name
#pragma once

#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace geosem {

class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count();
  }
  double ElapsedSeconds() const { return ElapsedMs() * 1e-3; }

 private:
  std::chrono::steady_clock::time_point start_;
};

struct TimerStats {
  size_t count = 0;
  double total_ms = 0, mean_ms = 0, median_ms = 0, min_ms = 0, max_ms = 0;
};

class Timers {
 public:
  static Timers& Global();
  void Add(const std::string& name, double ms);
  std::vector<double> Samples(const std::string& name) const;
  std::map<std::string, TimerStats> Summary() const;
  std::string SummaryText() const;  // one line per timer
  void Clear();

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::vector<double>> samples_;
};

// Records the scope's duration under `name` in Timers::Global() (or a given registry).
class ScopedTimer {
 public:
  explicit ScopedTimer(std::string name, Timers* timers = &Timers::Global())
      : name_(std::move(name)), timers_(timers) {}
  ~ScopedTimer() { timers_->Add(name_, watch_.ElapsedMs()); }
  ScopedTimer(const ScopedTimer&) = delete;
  ScopedTimer& operator=(const ScopedTimer&) = delete;

 private:
  std::string name_;
  Timers* timers_;
  Stopwatch watch_;
};

// Median of a sample (copy); 0 for an empty sample.
double Median(std::vector<double> v);

// The current time in UTC, ISO 8601 ("2026-12-21T12:00:00Z"): manifests, map provenance.
std::string UtcNowIso8601();

}  // namespace geosem
