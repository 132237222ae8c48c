// The factories behind open_source(), one per kind of source. Internal to perception/: each is
// implemented beside its source (sources/, sim/). Tests may call them directly.
#pragma once

#include <memory>
#include <string>

#include "perception/source.h"

namespace hri {

// `kinect`: the first Kinect on USB, colour plus depth registered to it.
Result<std::unique_ptr<FrameSource>> open_kinect_source(const SourceOptions& options);
// `fakenect:DIR`: a fakenect-record dump replayed through the real fakenect library.
Result<std::unique_ptr<FrameSource>> open_fakenect_source(const std::string& dir,
                                                          const SourceOptions& options);
// `recorded:DIR`: a folder written by `hri record` (format in perception/sources/README.md).
Result<std::unique_ptr<FrameSource>> open_recorded_source(const std::string& dir,
                                                          const SourceOptions& options);
// `sim:SCENARIO`: SCENARIO is a path to a scenario JSON file or the name of a bundled one.
Result<std::unique_ptr<FrameSource>> open_sim_source(const std::string& scenario,
                                                     const SourceOptions& options);

}  // namespace hri
