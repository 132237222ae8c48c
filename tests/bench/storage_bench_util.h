// Helpers shared by the storage benchmarks (bench_append, bench_latency, bench_reduce):
// command-line flags, timing, the spread over repetitions, payloads of a chosen size.
//
// Thread: everything here is used from the benchmark's main thread only.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/event.h"
#include "tests/test_util.h"

namespace hri::bench {

using Clock = std::chrono::steady_clock;

inline double seconds_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Flushes every dirty page on the machine before a timed region, so that write-back of an
// earlier repetition's (or another program's) files does not land inside this one's fsyncs.
inline void settle_disk() { ::sync(); }

// Median, min and max of the figures of repeated runs of one point.
struct Spread {
  double median = 0;
  double min = 0;
  double max = 0;
};

inline Spread spread(std::vector<double> v) {
  Spread s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  s.median = n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
  s.min = v.front();
  s.max = v.back();
  return s;
}

// The q-quantile (0..1) of sorted values, nearest rank.
inline double quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0;
  size_t rank = static_cast<size_t>(q * static_cast<double>(sorted.size()) + 0.999999);
  rank = std::clamp<size_t>(rank, 1, sorted.size());
  return sorted[rank - 1];
}

// "median [min..max]" with each figure printed by `format`.
inline std::string fmt_spread(const Spread& s, const char* format) {
  char buf[128];
  std::string out;
  std::snprintf(buf, sizeof buf, format, s.median);
  out += buf;
  out += " [";
  std::snprintf(buf, sizeof buf, format, s.min);
  out += buf;
  out += "..";
  std::snprintf(buf, sizeof buf, format, s.max);
  out += buf;
  out += "]";
  return out;
}

// "--name value", "--name=value" and bare "--name" (a switch). Unknown names are an error, so
// a mistyped flag never silently runs the default benchmark.
class Flags {
 public:
  Flags(int argc, char** argv, std::set<std::string> known, std::string usage)
      : usage_(std::move(usage)) {
    known.insert("help");
    for (int i = 1; i < argc; ++i) {
      std::string a = argv[i];
      if (a.rfind("--", 0) != 0) fail("unexpected argument '" + a + "'");
      a = a.substr(2);
      std::string value;
      if (auto eq = a.find('='); eq != std::string::npos) {
        value = a.substr(eq + 1);
        a = a.substr(0, eq);
      } else if (i + 1 < argc && std::string_view(argv[i + 1]).rfind("--", 0) != 0) {
        value = argv[++i];
      }
      if (!known.count(a)) fail("unknown flag --" + a);
      values_[a] = value;
    }
    if (has("help")) {
      std::printf("%s", usage_.c_str());
      std::exit(0);
    }
  }

  bool has(const std::string& name) const { return values_.count(name) > 0; }

  std::int64_t get_int(const std::string& name, std::int64_t fallback) const {
    auto it = values_.find(name);
    if (it == values_.end()) return fallback;
    try {
      size_t used = 0;
      const std::int64_t v = std::stoll(it->second, &used);
      if (used != it->second.size() || v < 0) throw std::invalid_argument("");
      return v;
    } catch (const std::exception&) {
      fail("--" + name + " needs a non-negative integer, not '" + it->second + "'");
    }
  }

  double get_double(const std::string& name, double fallback) const {
    auto it = values_.find(name);
    if (it == values_.end()) return fallback;
    try {
      size_t used = 0;
      const double v = std::stod(it->second, &used);
      if (used != it->second.size() || v <= 0) throw std::invalid_argument("");
      return v;
    } catch (const std::exception&) {
      fail("--" + name + " needs a positive number, not '" + it->second + "'");
    }
  }

  // A comma-separated list of non-negative integers, e.g. "--batches 1,100".
  std::vector<std::int64_t> get_list(const std::string& name,
                                     std::vector<std::int64_t> fallback) const {
    auto it = values_.find(name);
    if (it == values_.end()) return fallback;
    std::vector<std::int64_t> out;
    const std::string& list = it->second;
    for (size_t pos = 0; pos < list.size();) {
      const size_t comma = std::min(list.find(',', pos), list.size());
      const std::string item = list.substr(pos, comma - pos);
      try {
        size_t used = 0;
        const std::int64_t v = std::stoll(item, &used);
        if (used != item.size() || v < 0) throw std::invalid_argument("");
        out.push_back(v);
      } catch (const std::exception&) {
        fail("--" + name + " needs a comma-separated list of integers, not '" + list + "'");
      }
      pos = comma + 1;
    }
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& msg) const {
    std::fprintf(stderr, "error: %s\n\n%s", msg.c_str(), usage_.c_str());
    std::exit(2);
  }

  std::string usage_;
  std::map<std::string, std::string> values_;
};

// A test.sample payload (tests/data/schemas) whose compact JSON is `bytes` long (at least the
// 20 or so bytes of {"n":…,"text":""}).
inline nlohmann::json payload_of_size(std::int64_t n, size_t bytes) {
  nlohmann::json p = {{"n", n}, {"text", ""}};
  const size_t base = p.dump().size();
  std::string text(bytes > base ? bytes - base : 0, 'x');
  for (size_t i = 0; i < text.size(); ++i)
    text[i] = static_cast<char>('a' + (static_cast<size_t>(n) + i) % 26);
  p["text"] = std::move(text);
  return p;
}

// The event every storage benchmark appends: test.sample with a payload of `payload_bytes`.
inline Event bench_event(std::int64_t n, size_t payload_bytes) {
  Event e;
  e.type = "test.sample";
  e.source = "bench";
  e.session = "bench-session";
  e.occurred_at = 1'700'000'000'000'000 + n;
  e.payload = payload_of_size(n, payload_bytes);
  return e;
}

// Exits with a message when a storage call fails: a benchmark that hit an error has no figure.
inline void check(const Status& s, const char* what) {
  if (!s.ok()) {
    std::fprintf(stderr, "error: %s: %s\n", what, s.to_string().c_str());
    std::exit(1);
  }
}

}  // namespace hri::bench
