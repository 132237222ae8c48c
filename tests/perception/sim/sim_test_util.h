// Helpers for the simulator tests: small scenarios built in code, and running a source.
#pragma once

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "perception/sim/sim_source.h"

namespace hri::simtest {
using namespace hri::sim;

inline SourceOptions fast_options(std::uint64_t seed = 1) {
  SourceOptions o;
  o.realtime = false;
  o.fast_speech = true;
  o.seed = seed;
  o.data_root = HRI_SOURCE_DIR "/../shared/data";  // play_motion clips
  return o;
}

// Parses a scenario that the test expects to be valid.
inline Scenario scenario_from(const nlohmann::json& j) {
  auto s = parse_scenario(j.dump(), "test");
  if (!s.ok()) FAIL(s.status().to_string());
  return std::move(s).value();
}

inline std::unique_ptr<SimSource> source_from(const nlohmann::json& j,
                                              const SourceOptions& o = fast_options()) {
  return std::make_unique<SimSource>(scenario_from(j), o, "sim:test");
}

inline FramePtr next_frame(FrameSource& s) {
  auto f = s.next(std::chrono::milliseconds(1000));
  if (!f.ok()) FAIL(f.status().to_string());
  return *f;
}

inline nlohmann::json truth_of(const Frame& f) { return nlohmann::json::parse(f.truth_json); }

// A truth point [x, y, z].
inline Vec3 vec(const nlohmann::json& a) {
  return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()};
}

// A person standing `distance_m` in front of the default camera, facing it.
inline nlohmann::json standing_person(double distance_m, const std::string& skin = "medium") {
  return {{"id", "p"},
          {"skin", skin},
          {"shirt", "green"},
          {"trousers", "navy"},
          {"start", {{"x", distance_m}, {"y", 0.0}, {"facing_deg", 180}}}};
}

inline nlohmann::json base_scenario(double duration_s = 3) {
  return {{"format", "hri-scenario/1"},
          {"duration_s", duration_s},
          {"start_time_us", 1700000000000000}};
}

}  // namespace hri::simtest
