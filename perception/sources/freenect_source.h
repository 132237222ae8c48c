// The `kinect` and `fakenect:DIR` sources: one FrameSource over the libfreenect capture child
// (freenect_capture.h). The child is the hri executable itself run as `hri _freenect-capture`;
// for fakenect it runs with LD_LIBRARY_PATH on the fakenect replay library and FAKENECT_PATH on
// the dump. A reader thread owned by the source reads the child's pipe (capture_protocol.h),
// turns each depth+video pair into a Frame (raw disparity → mm, registered to colour,
// RGB → BGR) and queues it; next() takes from that queue.
//
// Errors (FrameSource contract):
//   open   kNotFound: no dump folder / no INDEX.txt; kCorruption: an INDEX.txt line or a file it
//          names is malformed or missing (named); kUnavailable: no Kinect, no libfreenect, or
//          the child could not start; kTimeout: the child did not answer within kOpenTimeout.
//   next   kTimeout: nothing within the timeout (a paused child, a gap in the dump);
//          kNotFound: the dump played through (unless options.loop, which restarts it);
//          kUnavailable: the device went away or the child died (the message says how, with the
//          tail of its stderr); kCorruption: a frame that is not 11-bit disparity, or a protocol
//          error (then the child is stopped and later calls answer kUnavailable).
//
// Frames: colour is the default CameraModel (Kinect colour camera, 640x480, 525 px); depth is
// registered to it by DepthRegistration (imaging.h) with the nominal Kinect extrinsics, or, for a
// live Kinect, by libfreenect's FREENECT_DEPTH_REGISTERED with the device's own calibration.
// time_us is the child's wall clock when the depth image arrived. fakenect paces a replay by the
// dump's timestamps whatever options.realtime says (the library sleeps between lines).
//
// Threads: one thread calls the FrameSource methods; the source's own reader thread does the
// rest. The destructor stops the reader, kills the child (SIGKILL) and reaps it.
#pragma once

#include <sys/types.h>

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "perception/imaging.h"
#include "perception/source.h"

namespace hri {

class FreenectSource final : public FrameSource {
 public:
  static constexpr std::chrono::milliseconds kOpenTimeout{10000};
  static constexpr std::size_t kReplayQueue = 4;  // frames; the reader waits when full
  static constexpr std::size_t kLiveQueue = 2;    // frames; the oldest is dropped when full

  struct Config {
    std::string name;                  // the spec: "kinect" or "fakenect:DIR"
    bool replay = false;               // fakenect
    std::string dump_dir;              // fakenect: the dump folder
    std::string library_dir;           // fakenect: the folder holding fakenect's libfreenect.so.0.5
    std::string helper_binary;         // the hri executable; empty: /proc/self/exe
    bool device_registration = false;  // live: FREENECT_DEPTH_REGISTERED instead of ours
    bool loop = false;                 // replay: start again at the end of the dump
  };

  // Checks the dump (replay), starts the child and waits for its hello.
  static Result<std::unique_ptr<FreenectSource>> open(Config config);

  ~FreenectSource() override;
  FreenectSource(const FreenectSource&) = delete;
  FreenectSource& operator=(const FreenectSource&) = delete;

  std::string name() const override { return config_.name; }
  Mode mode() const override { return config_.replay ? Mode::kReplay : Mode::kLive; }
  Result<FramePtr> next(std::chrono::milliseconds timeout) override;
  // Stops the child and starts a new one (a replay starts from the beginning).
  Status reopen() override;
  bool paced() const override { return true; }

  // The running capture child, or -1. Tests pause it (SIGSTOP) to make a stall.
  pid_t child_pid() const;
  // Frames a live source dropped because next() was not called fast enough.
  std::int64_t dropped_frames() const override;
  // Replay frames whose depth came big-endian and was swapped (see freenect_source.cpp).
  std::int64_t byte_swapped_frames() const { return byte_swapped_frames_; }

 private:
  struct Item {
    Status status;  // OK: `frame` is set
    FramePtr frame;
    bool end = false;    // the dump played through
    bool fatal = false;  // the child is gone or unusable
  };

  explicit FreenectSource(Config config);
  Status start_child();
  void stop_child();
  void reader_loop(std::stop_token stop);
  Status read_exact(void* buf, std::size_t n, std::chrono::steady_clock::time_point deadline,
                    const std::stop_token* stop);
  Result<FramePtr> make_frame(const std::vector<std::uint8_t>& payload);
  void push(Item item, const std::stop_token& stop);
  std::string reap_child(int wait_ms);

  const Config config_;
  const std::array<std::uint16_t, 2048> table_;
  DepthRegistration registration_;  // reader thread only
  std::int64_t next_index_ = 0;     // reader thread only
  std::vector<std::uint16_t> raw_;  // reader thread only: the frame's disparity
  std::atomic<std::int64_t> byte_swapped_frames_{0};
  int data_fd_ = -1, err_fd_ = -1, wake_fd_ = -1;  // set by start_child, before the reader runs
  std::string stderr_tail_;                        // reader thread (and start_child) only

  mutable std::mutex mu_;
  std::condition_variable_any cv_;
  std::deque<Item> queue_;      // GUARDED_BY(mu_)
  pid_t pid_ = -1;              // GUARDED_BY(mu_)
  std::int64_t dropped_ = 0;    // GUARDED_BY(mu_)
  std::int64_t delivered_ = 0;  // caller thread: frames next() returned
  bool dead_ = false;           // caller thread: a fatal item was returned
  bool ended_ = false;          // caller thread: the end was returned
  Status dead_status_;          // caller thread
  std::jthread reader_;
};

}  // namespace hri
