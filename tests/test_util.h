// Helpers shared by the test suites: temporary folders and the test event catalogue.
#pragma once

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "storage/events/catalogue.h"
#include "storage/events/event.h"

namespace hri::test {

// A fresh folder under $TMPDIR (or /tmp), removed with everything in it at scope exit.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    const char* base = std::getenv("TMPDIR");
    path_ = std::filesystem::path(base ? base : "/tmp") /
            ("hri-test-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string path() const { return path_.string(); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

inline std::string schema_dir() { return std::string(HRI_SOURCE_DIR) + "/tests/data/schemas"; }

// The builtin catalogue plus tests/data/schemas (test.sample, test.personal, test.decision).
inline const Catalogue& catalogue() {
  static const Catalogue cat = [] {
    Catalogue c = Catalogue::builtin();
    Status s = c.add_schema_dir(schema_dir());
    if (!s.ok()) throw std::runtime_error(s.to_string());
    return c;
  }();
  return cat;
}

// A valid test.sample event with payload {"n": n}.
inline Event sample(std::int64_t n, Micros at = 0) {
  Event e;
  e.type = "test.sample";
  e.source = "test";
  e.session = "s1";
  e.occurred_at = at ? at : 1'700'000'000'000'000 + n;
  e.payload = {{"n", n}};
  return e;
}

}  // namespace hri::test
