// BRANCH-ONLY STUB (sensing-sources): delete this file when merging with the sim part, which
// defines the real open_sim_source. It exists so that the `hri` executable links in this
// worktree, where source.cpp's open_source() references the sim factory.
#include "perception/source_kinds.h"

namespace hri {

Result<std::unique_ptr<FrameSource>> open_sim_source(const std::string& scenario,
                                                     const SourceOptions&) {
  return Status::Unavailable("sim:" + scenario + ": the simulator is not in this build");
}

}  // namespace hri
