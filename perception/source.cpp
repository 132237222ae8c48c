#include "perception/source.h"

#include "perception/source_kinds.h"

namespace hri {

Result<std::unique_ptr<FrameSource>> open_source(const std::string& spec,
                                                 const SourceOptions& options) {
  const auto colon = spec.find(':');
  const std::string kind = spec.substr(0, colon);
  const std::string arg = colon == std::string::npos ? std::string() : spec.substr(colon + 1);
  auto need_arg = [&](const char* what) -> Status {
    if (arg.empty())
      return Status::InvalidArgument("source '" + spec + "' needs " + what + " after the colon");
    return Status::Ok();
  };
  if (kind == "kinect") {
    if (!arg.empty()) return Status::InvalidArgument("source 'kinect' takes no argument");
    return open_kinect_source(options);
  }
  if (kind == "fakenect") {
    if (auto s = need_arg("a dump folder"); !s.ok()) return s;
    return open_fakenect_source(arg, options);
  }
  if (kind == "recorded") {
    if (auto s = need_arg("a recording folder"); !s.ok()) return s;
    return open_recorded_source(arg, options);
  }
  if (kind == "sim") {
    if (auto s = need_arg("a scenario file or bundled scenario name"); !s.ok()) return s;
    return open_sim_source(arg, options);
  }
  return Status::InvalidArgument("unknown source '" + spec +
                                 "': use kinect, fakenect:DIR, recorded:DIR or sim:SCENARIO");
}

}  // namespace hri
