// `hri record --source SPEC --out DIR [--frames N | --seconds S] [--fast]`: copies frames from
// any source (open_source) into a recorded folder (recording.h), with a progress line on stderr
// about once a second. SIGINT or SIGTERM stop it cleanly: the frames written so far form a valid
// recording. Bad frames (kCorruption / kInvalidArgument from the source) are reported on stderr,
// counted and skipped; stalls (kTimeout) are waited out; the end of a finite source ends the
// recording. Exit codes: 0 done, 1 a failure (named on stderr), 2 bad arguments.
// Main thread only (it installs signal handlers).
#pragma once

#include <string>
#include <vector>

namespace hri {

// `args` are the arguments after `record`.
int record_command(const std::vector<std::string>& args);

}  // namespace hri
