// Frame sources behind one interface (issue "RGB-D sensing"): `kinect`, `fakenect:DIR`,
// `recorded:DIR`, `sim:SCENARIO`. A source is pulled by one perception thread; next() blocks for
// at most the timeout it is given, so a stalled or unplugged device never hangs that thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri {

// A piece of audio a source captured or synthesised (the simulator's scripted speech). 16 kHz
// mono signed 16-bit PCM; the speech recogniser consumes it.
struct AudioClip {
  std::int64_t start_us = 0;          // when the first sample was spoken, µs since the epoch
  int sample_rate = 16000;            // Hz
  std::vector<std::int16_t> samples;  // mono PCM
  std::string speaker;                // person id in the scenario, when known
  std::string text;                   // what was said (ground truth; the recogniser ignores it)
  double snr_db = 0;                  // signal-to-noise ratio the noise was mixed at
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;

  // The spec it was opened with, e.g. "sim:demo" or "fakenect:/data/dump".
  virtual std::string name() const = 0;

  // The session mode of its events: live for a device, simulated for scenes, replay for
  // recordings and dumps.
  virtual Mode mode() const = 0;

  // The next frame, waiting at most `timeout`. Errors:
  //   kTimeout      no frame yet (a stall; call again)
  //   kNotFound     the end of a finite source (recording or dump played through)
  //   kUnavailable  the device went away; reopen() may bring it back
  //   kCorruption / kInvalidArgument  a bad frame, named in the message; the next call moves on
  virtual Result<FramePtr> next(std::chrono::milliseconds timeout) = 0;

  // Tries to bring a lost device back (a Kinect plugged in again). Sources that cannot lose
  // their device return OK.
  virtual Status reopen() { return Status::Ok(); }

  // Frames the source skipped because they were not asked for in time (a device delivers 30 fps
  // whether or not perception keeps up). Called from the pulling thread.
  virtual std::int64_t dropped_frames() const { return 0; }

  // Audio captured or synthesised since the last call, in time order.
  virtual std::vector<AudioClip> take_audio() { return {}; }

  // Events from the log that the source reacts to (the simulator answers robot.say). Called
  // from the thread that pulls frames, between next() calls.
  virtual void observe(const Event& /*event*/) {}

  // True when next() paces itself to real time (devices, and simulation with realtime on);
  // false when it returns frames as fast as they are asked for.
  virtual bool paced() const = 0;
};

struct SourceOptions {
  bool realtime = true;      // pace recordings, dumps and simulations at their frame rate
  bool fast_speech = false;  // simulator: pass scripted words as text, no audio synthesis
  std::uint64_t seed = 1;    // simulator noise and behaviour
  bool loop = false;         // start a finite source again at its end
  // Simulator: the folder that play_motion clips are named relative to (the shared data sets;
  // a relative path is taken from the working directory).
  std::string data_root = "../shared/data";
  // The hri executable, run as the fakenect/kinect capture child (`hri _freenect-capture`);
  // empty: this process's own executable (/proc/self/exe). Tests set it to the built hri.
  std::string helper_binary;
};

// Opens a source from its spec. Unknown kinds, missing folders, a fakenect folder without
// INDEX.txt, a scenario that does not parse or names an unknown object: an error that says so.
// `kinect` with no device attached answers kUnavailable quickly.
Result<std::unique_ptr<FrameSource>> open_source(const std::string& spec,
                                                 const SourceOptions& options = {});

// open_source(), except that a device that is not there yet (kUnavailable: no Kinect plugged
// in) is not an error: the source starts lost, next() answers kUnavailable, and each reopen()
// tries to open it again. Other failures (bad spec, missing folder) are returned as they are.
Result<std::unique_ptr<FrameSource>> open_source_retrying(const std::string& spec,
                                                          const SourceOptions& options = {});

}  // namespace hri
