// Recorded folders (`recorded:DIR`): frames written by `hri record` (record_command.h) or by a
// RecordingWriter, read back by RecordedSource. Format version 1:
//
//   DIR/camera.json   {"format": "hri-recording", "version": 1,
//                      "camera": {"width": 640, "height": 480, "fx": …, "fy": …, "cx": …,
//                                 "cy": …, "x": …, "y": …, "height_m": …, "yaw": …, "tilt": …},
//                      "source": "<spec it was recorded from>"}
//                     The intrinsics hold for every frame; the pose is the first frame's.
//   DIR/index.csv     header "index,time_us,color,depth,x,y,height_m,yaw,tilt", then one line a
//                     frame in time order: its index, capture time (µs since the epoch), the
//                     colour and depth files relative to DIR, and its camera pose (doubles with
//                     17 significant digits, so they read back exactly). A reader also accepts
//                     the 4-column form "index,time_us,color,depth" (pose from camera.json).
//   DIR/color/NNNNNN.png   8-bit, 3 channels, camera size (BGR in memory, standard PNG on disk)
//   DIR/depth/NNNNNN.png   16-bit, 1 channel, camera size, millimetres along z, 0 = no reading
//
//   DIR/truth/NNNNNN.json  optional: the frame's truth_json (recordings of simulated scenes), one
//                          JSON object, read back into Frame::truth_json
//
// The writer appends an index line only after both images
// are on disk, so a recording cut short (crash, SIGKILL) is a valid shorter recording.
//
// Threads: each object is used by one thread at a time.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "perception/source.h"

namespace hri {

constexpr int kRecordingVersion = 1;

class RecordingWriter {
 public:
  // Creates DIR (and its color/ and depth/ folders). A DIR that already holds an index.csv is
  // refused (kInvalidArgument): a recording is never overwritten. `source` is noted in
  // camera.json.
  static Result<std::unique_ptr<RecordingWriter>> open(const std::string& dir,
                                                       const std::string& source = "");
  ~RecordingWriter();  // closes (errors at that point are lost: call close() to see them)
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  // Writes one frame. kInvalidArgument for a frame whose buffers do not match its camera size or
  // whose intrinsics differ from the first frame's; kIoError when a file cannot be written.
  Status add(const Frame& frame);
  // Flushes and closes index.csv. Further add() calls fail.
  Status close();

  std::int64_t frames() const { return frames_; }
  const std::string& dir() const { return dir_; }

 private:
  RecordingWriter(std::string dir, std::string source, std::FILE* index);
  std::string dir_, source_;
  std::FILE* index_;
  std::int64_t frames_ = 0;
  bool have_camera_ = false;
  CameraModel camera_;
};

class RecordedSource final : public FrameSource {
 public:
  // Reads camera.json and index.csv. kNotFound: no such folder, or a missing camera.json or
  // index.csv; kCorruption: either does not parse (the file and line are named);
  // kNotSupported: a newer format version. Frame files are checked when their frame is read.
  static Result<std::unique_ptr<RecordedSource>> open(const std::string& dir,
                                                      const SourceOptions& options);

  std::string name() const override { return "recorded:" + dir_; }
  Mode mode() const override { return Mode::kReplay; }
  // Frames in index order. With options.realtime each is held back until its time relative to
  // the first frame has passed on the steady clock (so a wait longer than `timeout` answers
  // kTimeout and the same frame comes next); otherwise at once. A frame whose file is missing,
  // does not decode, or has the wrong size or type answers kCorruption naming the file, and the
  // next call moves on. At the end: kNotFound, or with options.loop the first frame again, its
  // time_us (and index) shifted past the previous pass so time keeps increasing.
  Result<FramePtr> next(std::chrono::milliseconds timeout) override;
  bool paced() const override { return realtime_; }

  std::size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    std::int64_t index = 0, time_us = 0;
    std::string color, depth;  // paths relative to the folder
    CameraModel camera;        // intrinsics from camera.json, pose from the line
  };
  RecordedSource(std::string dir, bool realtime, bool loop);
  Result<FramePtr> load(const Entry& e, std::int64_t pass) const;

  std::string dir_;
  bool realtime_, loop_;
  std::vector<Entry> entries_;
  std::size_t pos_ = 0;
  std::int64_t pass_ = 0;
  std::int64_t pass_span_us_ = 0;  // time shift per loop pass
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;  // steady time of the first frame of a pass
};

}  // namespace hri
