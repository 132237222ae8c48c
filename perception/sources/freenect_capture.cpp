#include "perception/sources/freenect_capture.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "perception/sources/capture_protocol.h"
#include "storage/events/status.h"

#if HRI_WITH_FREENECT
#include <libfreenect.h>
#endif

namespace hri {
namespace {

using capture::MsgType;

int g_out = -1;                     // the protocol fd (the original stdout)
std::atomic<bool> g_broken{false};  // a write failed: the parent is gone

bool write_all(const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0 && !g_broken) {
    const ssize_t w = ::write(g_out, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      g_broken = true;
      return false;
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return !g_broken;
}

bool send_header(MsgType type, std::size_t payload) {
  capture::MsgHeader h;
  std::memcpy(h.magic, capture::kMagic, 4);
  h.type = static_cast<std::uint32_t>(type);
  h.payload_bytes = static_cast<std::uint32_t>(payload);
  return write_all(&h, sizeof h);
}

int send_error(Status::Code code, const std::string& message) {
  const auto c = static_cast<std::uint32_t>(code);
  if (send_header(MsgType::kError, sizeof c + message.size())) {
    write_all(&c, sizeof c);
    write_all(message.data(), message.size());
  }
  return 3;
}

std::int64_t realtime_us() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

#if HRI_WITH_FREENECT

constexpr int kWidth = 640, kHeight = 480;
// A live stream that has delivered nothing for this long is checked for a vanished device.
constexpr double kLiveStallCheckS = 2.0;

// Callback side (the libfreenect thread, which is main): the next frame message, which the
// callbacks fill in place (header, then the latest depth and video images).
struct Pending {
  std::vector<std::uint8_t> msg;
  std::size_t depth_bytes = 0, video_bytes = 0;
  bool depth_fresh = false, video_fresh = false;
  capture::CaptureFrameHeader header{};
  std::int64_t last_pair_us = 0;

  std::size_t size() const {
    return sizeof(capture::MsgHeader) + sizeof header + depth_bytes + video_bytes;
  }
  std::uint8_t* depth() { return msg.data() + sizeof(capture::MsgHeader) + sizeof header; }
  std::uint8_t* video() { return depth() + depth_bytes; }
};
Pending g_pending;

// One frame message between the callbacks and the writer thread, so that a callback only
// copies its image: a callback that blocks on the pipe would stall libusb (dropped USB packets)
// and, in fakenect, slow the replay, since fakenect does not count the callback's time in its
// pacing. A replay waits for the writer (no frame is lost); a live stream replaces an unsent
// frame.
struct Mailbox {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<std::uint8_t> slot;  // GUARDED_BY(mu): one whole frame message
  bool full = false;               // GUARDED_BY(mu)
  bool closing = false;            // GUARDED_BY(mu)
  bool replay = false;
};
Mailbox g_box;

void maybe_send_pair() {
  Pending& p = g_pending;
  if (!p.depth_fresh || !p.video_fresh) return;
  p.depth_fresh = p.video_fresh = false;
  p.last_pair_us = realtime_us();
  capture::MsgHeader h;
  std::memcpy(h.magic, capture::kMagic, 4);
  h.type = static_cast<std::uint32_t>(MsgType::kFrame);
  h.payload_bytes = static_cast<std::uint32_t>(p.size() - sizeof h);
  std::memcpy(p.msg.data(), &h, sizeof h);
  std::memcpy(p.msg.data() + sizeof h, &p.header, sizeof p.header);
  std::unique_lock lock(g_box.mu);
  if (g_box.replay) g_box.cv.wait(lock, [] { return !g_box.full || g_broken; });
  if (g_broken) return;
  g_box.slot.swap(p.msg);  // a live stream's unsent frame comes back here and is overwritten
  g_box.full = true;
  lock.unlock();
  g_box.cv.notify_all();
  p.msg.resize(p.size());
}

void writer_main() {
  std::vector<std::uint8_t> mine;
  for (;;) {
    {
      std::unique_lock lock(g_box.mu);
      g_box.cv.wait(lock, [] { return g_box.full || g_box.closing; });
      if (!g_box.full) return;  // closing, and everything sent
      mine.swap(g_box.slot);
      g_box.full = false;
    }
    g_box.cv.notify_all();
    if (!write_all(mine.data(), mine.size())) {
      std::lock_guard lock(g_box.mu);  // so a waiting callback cannot miss g_broken
      g_box.cv.notify_all();
      return;
    }
  }
}

void on_depth(freenect_device*, void* data, uint32_t stamp) {
  Pending& p = g_pending;
  std::memcpy(p.depth(), data, p.depth_bytes);
  p.header.depth_time_us = realtime_us();
  p.header.depth_stamp = stamp;
  p.depth_fresh = true;
  maybe_send_pair();
}

void on_video(freenect_device*, void* data, uint32_t stamp) {
  Pending& p = g_pending;
  std::memcpy(p.video(), data, p.video_bytes);
  p.header.video_time_us = realtime_us();
  p.header.video_stamp = stamp;
  p.video_fresh = true;
  maybe_send_pair();
}

int run_capture(bool replay, bool registered, pid_t parent) {
  freenect_context* ctx = nullptr;
  if (freenect_init(&ctx, nullptr) < 0 || ctx == nullptr)
    return send_error(Status::Code::kUnavailable,
                      "freenect_init failed (no USB access for libfreenect?)");
  freenect_set_log_level(ctx, FREENECT_LOG_WARNING);
  freenect_select_subdevices(ctx, FREENECT_DEVICE_CAMERA);
  const int devices = freenect_num_devices(ctx);
  if (devices <= 0) {
    freenect_shutdown(ctx);
    return send_error(Status::Code::kUnavailable,
                      "no Kinect found (freenect_num_devices = " + std::to_string(devices) + ")");
  }
  freenect_device* dev = nullptr;
  if (freenect_open_device(ctx, &dev, 0) < 0 || dev == nullptr) {
    freenect_shutdown(ctx);
    return send_error(Status::Code::kUnavailable,
                      "freenect_open_device(0) failed: the Kinect is busy or not accessible");
  }
  const freenect_frame_mode dmode = freenect_find_depth_mode(
      FREENECT_RESOLUTION_MEDIUM, registered ? FREENECT_DEPTH_REGISTERED : FREENECT_DEPTH_11BIT);
  const freenect_frame_mode vmode =
      freenect_find_video_mode(FREENECT_RESOLUTION_MEDIUM, FREENECT_VIDEO_RGB);
  if (!dmode.is_valid || !vmode.is_valid || dmode.width != kWidth || dmode.height != kHeight ||
      vmode.width != kWidth || vmode.height != kHeight || dmode.bytes != kWidth * kHeight * 2 ||
      vmode.bytes != kWidth * kHeight * 3 || freenect_set_depth_mode(dev, dmode) < 0 ||
      freenect_set_video_mode(dev, vmode) < 0) {
    freenect_close_device(dev);
    freenect_shutdown(ctx);
    return send_error(Status::Code::kUnavailable,
                      "the Kinect refused 640x480 depth (11-bit or registered) + RGB video");
  }
  Pending& p = g_pending;
  p.depth_bytes = static_cast<std::size_t>(dmode.bytes);
  p.video_bytes = static_cast<std::size_t>(vmode.bytes);
  p.msg.assign(p.size(), 0);
  p.header.width = kWidth;
  p.header.height = kHeight;
  p.header.depth_format = static_cast<std::uint32_t>(
      registered ? capture::DepthFormat::kRegisteredMm : capture::DepthFormat::kRaw11Bit);
  freenect_set_depth_callback(dev, on_depth);
  freenect_set_video_callback(dev, on_video);
  if (freenect_start_depth(dev) < 0 || freenect_start_video(dev) < 0) {
    freenect_close_device(dev);
    freenect_shutdown(ctx);
    return send_error(Status::Code::kUnavailable, "the Kinect would not start its streams");
  }
  const capture::CaptureHello hello{static_cast<std::uint32_t>(devices), replay ? 1u : 0u};
  if (!send_header(MsgType::kHello, sizeof hello) || !write_all(&hello, sizeof hello)) return 0;
  g_box.replay = replay;
  std::thread writer(writer_main);
  // Sends what is queued, then stops the writer: the end or error message must come last.
  auto finish_frames = [&] {
    {
      std::lock_guard lock(g_box.mu);
      g_box.closing = true;
    }
    g_box.cv.notify_all();
    writer.join();
  };

  int rc = 0;
  p.last_pair_us = realtime_us();
  while (!g_broken) {
    if (parent > 0 && getppid() != parent) break;  // orphaned: nobody reads us
    timeval tv{0, 250000};
    const int r = replay ? freenect_process_events(ctx) : freenect_process_events_timeout(ctx, &tv);
    if (r < 0) {
      // fakenect returns -1 once INDEX.txt has no more lines; the real library on a USB error.
      finish_frames();
      if (replay) {
        send_header(MsgType::kEnd, 0);
      } else {
        rc = send_error(Status::Code::kUnavailable,
                        "the Kinect stopped streaming (freenect_process_events returned " +
                            std::to_string(r) + ")");
      }
      break;
    }
    if (!replay && (realtime_us() - p.last_pair_us) * 1e-6 > kLiveStallCheckS) {
      if (freenect_num_devices(ctx) <= 0) {
        finish_frames();
        rc = send_error(Status::Code::kUnavailable, "the Kinect disappeared from USB");
        break;
      }
      p.last_pair_us = realtime_us();
    }
  }
  if (writer.joinable()) finish_frames();
  freenect_stop_depth(dev);
  freenect_stop_video(dev);
  freenect_close_device(dev);
  freenect_shutdown(ctx);
  return rc;
}

#endif  // HRI_WITH_FREENECT

}  // namespace

int freenect_capture_main(const std::vector<std::string>& args) {
  bool replay = false, registered = false;
  pid_t parent = 0;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--replay") {
      replay = true;
    } else if (args[i] == "--depth" && i + 1 < args.size()) {
      const std::string& v = args[++i];
      if (v != "raw" && v != "registered") {
        std::fprintf(stderr, "hri _freenect-capture: --depth takes raw or registered\n");
        return 2;
      }
      registered = v == "registered";
    } else if (args[i] == "--parent" && i + 1 < args.size()) {
      parent = static_cast<pid_t>(std::atol(args[++i].c_str()));
    } else {
      std::fprintf(stderr,
                   "usage: hri _freenect-capture [--replay] [--depth raw|registered] "
                   "[--parent PID]\n(internal: the kinect/fakenect sources run it)\n");
      return 2;
    }
  }
  // The protocol keeps the original stdout; everything the library prints goes to stderr.
  g_out = fcntl(STDOUT_FILENO, F_DUPFD_CLOEXEC, 3);
  if (g_out < 0 || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) return 2;
  signal(SIGPIPE, SIG_IGN);  // a gone parent shows as EPIPE
  signal(SIGINT, SIG_IGN);   // Ctrl-C is for the parent, which stops us when it stops
#if HRI_WITH_FREENECT
  return run_capture(replay, registered, parent);
#else
  (void)replay;
  (void)registered;
  (void)parent;
  return send_error(Status::Code::kUnavailable,
                    "this hri was built without libfreenect (HRI_WITH_FREENECT=OFF)");
#endif
}

}  // namespace hri
