// The capture child behind the kinect and fakenect sources: `hri _freenect-capture [--replay]
// [--depth raw|registered] [--parent PID]`, started by FreenectSource (freenect_source.h).
//
// It opens Kinect 0 through whichever libfreenect the dynamic loader gives it (the real one, or
// fakenect's replay library when LD_LIBRARY_PATH points at it, with FAKENECT_PATH naming the
// dump), streams depth (FREENECT_DEPTH_11BIT, or FREENECT_DEPTH_REGISTERED with `--depth
// registered`) and RGB video at 640x480 through the callback API, pairs each depth image with a
// video image, and writes the pairs to its stdout in the protocol of capture_protocol.h. Running
// in its own process, a wedged USB device or a replay library that exits on a bad file cannot
// hang or kill the server; and fakenect has the real library's soname, so the two cannot share
// one process anyway.
//
// Anything the library prints goes to stderr (fd 1 is moved there; the protocol has its own fd).
// The child exits when it has sent `error` or `end`, when its stdout breaks (the parent went
// away), or when the process `--parent PID` is no longer its parent.
//
// Exit codes: 0 after `end` or a broken pipe, 2 for bad arguments, 3 after `error`.
// Main thread only (it is the child's main).
#pragma once

#include <string>
#include <vector>

namespace hri {

// Called by server/main.cpp for the hidden subcommand `_freenect-capture`; `args` are the
// arguments after it.
int freenect_capture_main(const std::vector<std::string>& args);

}  // namespace hri
