// fakenect dump layout, as Debian's libfreenect 0.5.3 fakenect library reads it (fakenect.c):
//   DIR/INDEX.txt   one file name per line, in playback order; reading stops at the first empty
//                   line or at the end of the file
//   <t>-<time>-<stamp>-...  each line is parsed with sscanf("%c-%lf-%u-%*s"): t is 'd' (depth),
//                   'r' (RGB) or 'a' (accelerometer); time is the recording's wall clock in
//                   seconds (playback sleeps the recorded gap between lines); stamp is the
//                   device timestamp handed to the callback. fakenect-record writes
//                   "%c-%f-%u.%s", e.g. d-1294101724.497065-2236434812.pgm.
//   d-*.pgm         a one-line header ("P5 640 480 65535\n") then 640x480 16-bit raw disparity
//                   samples, copied to the callback as they are: in the byte order of the
//                   machine that recorded them (little-endian), not PGM's big-endian.
//   r-*.ppm         "P6 640 480 255\n" then 640x480 RGB bytes.
//   a-*.dump        a raw freenect_raw_tilt_state (other sizes: a warning, dummy values).
// A missing file makes fakenect exit(1) and a short one makes it read past its buffer, so open()
// checks every line first and names the first bad one.
#include "perception/sources/freenect_source.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/eventfd.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "perception/source_kinds.h"
#include "perception/sources/capture_protocol.h"

extern char** environ;

namespace hri {
namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kStderrTail = 2048;
constexpr int kWidth = 640, kHeight = 480;

Status status_from_code(std::uint32_t code, const std::string& msg) {
  using C = Status::Code;
  switch (static_cast<C>(code)) {
    case C::kNotFound:
      return Status::NotFound(msg);
    case C::kInvalidArgument:
      return Status::InvalidArgument(msg);
    case C::kCorruption:
      return Status::Corruption(msg);
    case C::kIoError:
      return Status::IoError(msg);
    case C::kTimeout:
      return Status::Timeout(msg);
    default:
      return Status::Unavailable(msg);
  }
}

// Checks one image a dump line names: PGM/PPM magic, 640x480, and enough bytes after the
// one-line header for fakenect's memcpy.
Status check_image(const std::filesystem::path& path, const std::string& line, int line_no,
                   const char* magic, std::size_t bytes) {
  const std::string where = "INDEX.txt line " + std::to_string(line_no) + " (" + line + ")";
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Corruption(where + ": " + path.string() + " is missing or unreadable");
  std::string header;
  std::getline(in, header);
  if (!in) return Status::Corruption(where + ": " + path.string() + " has no header line");
  char m[3] = {};
  int w = 0, h = 0, maxval = 0;
  if (std::sscanf(header.c_str(), "%2s %d %d %d", m, &w, &h, &maxval) != 4 ||
      std::strcmp(m, magic) != 0 || w != kWidth || h != kHeight)
    return Status::Corruption(where + ": " + path.string() + " header '" + header + "' is not '" +
                              magic + " 640 480 ...' on one line");
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec || size < header.size() + 1 + bytes)
    return Status::Corruption(where + ": " + path.string() + " holds " +
                              std::to_string(ec ? 0 : size - header.size() - 1) +
                              " bytes of samples, fakenect reads " + std::to_string(bytes));
  return Status::Ok();
}

Status check_dump(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status::NotFound("fakenect dump folder '" + dir + "' does not exist");
  const fs::path index = fs::path(dir) / "INDEX.txt";
  std::ifstream in(index);
  if (!in)
    return Status::NotFound("'" + dir +
                            "' is not a fakenect dump: it has no INDEX.txt (record one with "
                            "fakenect-record)");
  std::string line;
  int line_no = 0, images = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) break;  // fakenect stops here too
    char type = 0;
    double t = 0;
    unsigned stamp = 0;
    if (std::sscanf(line.c_str(), "%c-%lf-%u", &type, &t, &stamp) != 3)
      return Status::Corruption("fakenect dump " + dir + ": INDEX.txt line " +
                                std::to_string(line_no) + " '" + line +
                                "' is not <type>-<seconds>-<timestamp>...");
    const fs::path file = fs::path(dir) / line;
    Status s;
    if (type == 'd') {
      s = check_image(file, line, line_no, "P5", kWidth * kHeight * 2);
      ++images;
    } else if (type == 'r') {
      s = check_image(file, line, line_no, "P6", kWidth * kHeight * 3);
      ++images;
    } else if (!fs::is_regular_file(file, ec)) {
      s = Status::Corruption("INDEX.txt line " + std::to_string(line_no) + ": " + file.string() +
                             " is missing");
    }
    if (!s.ok()) return s.with_context("fakenect dump " + dir);
  }
  if (images == 0)
    return Status::Corruption("fakenect dump " + dir + ": INDEX.txt names no depth or RGB image");
  return Status::Ok();
}

std::string self_exe() {
  char buf[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return "/proc/self/exe";
  return std::string(buf, static_cast<std::size_t>(n));
}

std::string describe_wait_status(int st) {
  if (WIFEXITED(st)) return "exited with status " + std::to_string(WEXITSTATUS(st));
  if (WIFSIGNALED(st)) return std::string("was killed by signal ") + strsignal(WTERMSIG(st));
  return "stopped";
}

}  // namespace

FreenectSource::FreenectSource(Config config)
    : config_(std::move(config)),
      table_(kinect_depth_table()),
      registration_(kinect_ir_camera(), CameraModel{}, kinect_ir_to_colour()) {}

Result<std::unique_ptr<FreenectSource>> FreenectSource::open(Config config) {
  if (config.replay) {
    if (Status s = check_dump(config.dump_dir); !s.ok()) return s;
    const std::string lib = config.library_dir + "/libfreenect.so.0.5";
    if (access(lib.c_str(), R_OK) != 0)
      return Status::Unavailable("fakenect replay library " + lib +
                                 " is missing (install libfreenect-dev)");
    config.dump_dir = std::filesystem::absolute(config.dump_dir).string();
  }
  if (config.helper_binary.empty()) config.helper_binary = self_exe();
  std::unique_ptr<FreenectSource> src(new FreenectSource(std::move(config)));
  if (Status s = src->start_child(); !s.ok()) return s;
  return src;
}

FreenectSource::~FreenectSource() { stop_child(); }

Status FreenectSource::start_child() {
  int data[2], err[2];
  if (pipe2(data, O_CLOEXEC) != 0) return Status::IoError(std::string("pipe: ") + strerror(errno));
  if (pipe2(err, O_CLOEXEC) != 0) {
    close(data[0]);
    close(data[1]);
    return Status::IoError(std::string("pipe: ") + strerror(errno));
  }
  fcntl(data[0], F_SETPIPE_SZ, 1 << 20);  // a whole frame fits (best effort)
  wake_fd_ = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);

  std::vector<std::string> args = {config_.helper_binary, "_freenect-capture"};
  if (config_.replay) args.push_back("--replay");
  args.insert(args.end(), {"--depth", config_.device_registration ? "registered" : "raw",
                           "--parent", std::to_string(getpid())});
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) {
    const std::string kv = *e;
    if (config_.replay &&
        (kv.rfind("LD_LIBRARY_PATH=", 0) == 0 || kv.rfind("FAKENECT_PATH=", 0) == 0))
      continue;
    env.push_back(kv);
  }
  if (config_.replay) {
    const char* old = getenv("LD_LIBRARY_PATH");
    env.push_back("LD_LIBRARY_PATH=" + config_.library_dir +
                  (old && *old ? std::string(":") + old : std::string()));
    env.push_back("FAKENECT_PATH=" + config_.dump_dir);
  }
  std::vector<char*> argv, envp;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);

  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&fa, data[1], 1);
  posix_spawn_file_actions_adddup2(&fa, err[1], 2);
  pid_t pid = -1;
  const int rc =
      posix_spawn(&pid, config_.helper_binary.c_str(), &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  close(data[1]);
  close(err[1]);
  data_fd_ = data[0];
  err_fd_ = err[0];
  if (rc != 0) {
    close(data_fd_);
    close(err_fd_);
    close(wake_fd_);
    data_fd_ = err_fd_ = wake_fd_ = -1;
    return Status::Unavailable(config_.name + ": cannot start the capture child " +
                               config_.helper_binary + ": " + strerror(rc));
  }
  {
    std::lock_guard lock(mu_);
    pid_ = pid;
    queue_.clear();
  }
  dead_ = ended_ = false;
  stderr_tail_.clear();

  // The first message says whether the device opened.
  capture::MsgHeader h{};
  const auto deadline = Clock::now() + kOpenTimeout;
  Status s = read_exact(&h, sizeof h, deadline, nullptr);
  std::vector<std::uint8_t> payload;
  if (s.ok() &&
      (std::memcmp(h.magic, capture::kMagic, 4) != 0 || h.payload_bytes > capture::kMaxPayload)) {
    s = Status::Corruption(config_.name + ": the capture child " + config_.helper_binary +
                           " does not speak the capture protocol");
  }
  if (s.ok()) {
    payload.resize(h.payload_bytes);
    s = read_exact(payload.data(), payload.size(), deadline, nullptr);
  }
  if (s.ok()) {
    const auto type = static_cast<capture::MsgType>(h.type);
    if (type == capture::MsgType::kError && payload.size() >= 4) {
      std::uint32_t code;
      std::memcpy(&code, payload.data(), 4);
      s = status_from_code(code,
                           config_.name + ": " + std::string(payload.begin() + 4, payload.end()));
    } else if (type != capture::MsgType::kHello ||
               payload.size() != sizeof(capture::CaptureHello)) {
      s = Status::Corruption(config_.name + ": the capture child sent message type " +
                             std::to_string(h.type) + " before its hello");
    }
  } else if (s.code() == Status::Code::kUnavailable) {  // EOF
    s = Status::Unavailable(config_.name + ": the capture child " + reap_child(1000) +
                            " before answering" +
                            (stderr_tail_.empty() ? "" : ": " + stderr_tail_));
  }
  if (!s.ok()) {
    stop_child();
    return s;
  }
  reader_ = std::jthread([this](std::stop_token st) { reader_loop(st); });
  return Status::Ok();
}

// Reads exactly n bytes of the protocol, draining the child's stderr meanwhile. Returns
// kUnavailable at EOF ("eof"), kTimeout at the deadline, kAborted-like kUnavailable("stopping")
// when `stop` is requested.
Status FreenectSource::read_exact(void* buf, std::size_t n, Clock::time_point deadline,
                                  const std::stop_token* stop) {
  auto* p = static_cast<std::uint8_t*>(buf);
  std::size_t got = 0;
  while (got < n) {
    if (stop && stop->stop_requested()) return Status::Unavailable("stopping");
    int wait_ms = 200;
    if (deadline != Clock::time_point::max()) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0)
        return Status::Timeout(config_.name + ": the capture child did not answer within " +
                               std::to_string(kOpenTimeout.count() / 1000) + " s");
      wait_ms = static_cast<int>(std::min<long long>(left, wait_ms));
    }
    pollfd fds[3] = {{data_fd_, POLLIN, 0}, {err_fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
    const int r = poll(fds, err_fd_ >= 0 ? 3 : 1, wait_ms);
    if (r < 0 && errno != EINTR) return Status::IoError(std::string("poll: ") + strerror(errno));
    if (r <= 0) continue;
    if (err_fd_ >= 0 && (fds[1].revents & (POLLIN | POLLHUP))) {
      char tmp[1024];
      const ssize_t k = ::read(err_fd_, tmp, sizeof tmp);
      if (k > 0) {
        stderr_tail_.append(tmp, static_cast<std::size_t>(k));
        if (stderr_tail_.size() > kStderrTail)
          stderr_tail_.erase(0, stderr_tail_.size() - kStderrTail);
      } else if (k == 0) {
        close(err_fd_);
        err_fd_ = -1;
      }
    }
    if (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) {
      const ssize_t k = ::read(data_fd_, p + got, n - got);
      if (k < 0 && errno != EINTR && errno != EAGAIN)
        return Status::IoError(std::string("read: ") + strerror(errno));
      if (k == 0) return Status::Unavailable(got == 0 ? "eof" : "eof mid-message");
      if (k > 0) got += static_cast<std::size_t>(k);
    }
  }
  return Status::Ok();
}

std::string FreenectSource::reap_child(int wait_ms) {
  pid_t pid;
  {
    std::lock_guard lock(mu_);
    pid = pid_;
  }
  if (pid <= 0) return "had already ended";
  // Wait for the exit without reaping (WNOWAIT), so the pid stays ours until we reap it under
  // the lock that kill() takes.
  const auto until = Clock::now() + std::chrono::milliseconds(wait_ms);
  siginfo_t info{};
  for (;;) {
    info.si_pid = 0;
    if (waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 &&
        info.si_pid == pid)
      break;
    if (Clock::now() >= until) return "stopped answering (still running)";
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::lock_guard lock(mu_);
  int st = 0;
  if (waitpid(pid, &st, 0) != pid) return "ended";
  pid_ = -1;
  std::string d = describe_wait_status(st);
  // Give the stderr tail a chance to include the child's last words.
  if (err_fd_ >= 0) {
    char tmp[1024];
    int fl = fcntl(err_fd_, F_GETFL);
    fcntl(err_fd_, F_SETFL, fl | O_NONBLOCK);
    ssize_t k;
    while ((k = ::read(err_fd_, tmp, sizeof tmp)) > 0) stderr_tail_.append(tmp, k);
    if (stderr_tail_.size() > kStderrTail) stderr_tail_.erase(0, stderr_tail_.size() - kStderrTail);
  }
  return d;
}

void FreenectSource::stop_child() {
  if (reader_.joinable()) {
    reader_.request_stop();
    if (wake_fd_ >= 0) {
      const std::uint64_t one = 1;
      [[maybe_unused]] ssize_t w = ::write(wake_fd_, &one, sizeof one);
    }
    cv_.notify_all();
  }
  {
    std::lock_guard lock(mu_);
    if (pid_ > 0) kill(pid_, SIGKILL);
  }
  if (reader_.joinable()) reader_.join();
  reader_ = std::jthread();
  reap_child(5000);
  for (int* fd : {&data_fd_, &err_fd_, &wake_fd_}) {
    if (*fd >= 0) close(*fd);
    *fd = -1;
  }
  std::lock_guard lock(mu_);
  queue_.clear();
}

void FreenectSource::push(Item item, const std::stop_token& stop) {
  std::unique_lock lock(mu_);
  const bool terminal = item.end || item.fatal;
  if (config_.replay) {
    if (!terminal) cv_.wait(lock, stop, [&] { return queue_.size() < kReplayQueue; });
    if (stop.stop_requested()) return;
  } else if (!terminal) {
    while (queue_.size() >= kLiveQueue && queue_.front().frame) {
      queue_.pop_front();
      ++dropped_;
    }
  }
  queue_.push_back(std::move(item));
  cv_.notify_all();
}

void FreenectSource::reader_loop(std::stop_token stop) {
  std::vector<std::uint8_t> payload;
  const auto forever = Clock::time_point::max();
  auto child_gone = [&](const std::string& how) {
    Item it;
    it.fatal = true;
    it.status =
        Status::Unavailable(config_.name + ": the capture child " + how + " " + reap_child(1000) +
                            (stderr_tail_.empty() ? "" : ": " + stderr_tail_));
    push(std::move(it), stop);
  };
  auto protocol_error = [&](const std::string& what) {
    {
      std::lock_guard lock(mu_);
      if (pid_ > 0) kill(pid_, SIGKILL);
    }
    reap_child(1000);
    Item it;
    it.fatal = true;
    it.status = Status::Corruption(config_.name + ": capture protocol error: " + what);
    push(std::move(it), stop);
  };
  while (!stop.stop_requested()) {
    capture::MsgHeader h{};
    Status s = read_exact(&h, sizeof h, forever, &stop);
    if (stop.stop_requested()) return;
    if (!s.ok()) {
      if (s.message() == "eof")
        child_gone("ended the stream:");
      else if (s.message() == "eof mid-message")
        child_gone("broke off in a message header:");
      else
        protocol_error(s.message());
      return;
    }
    if (std::memcmp(h.magic, capture::kMagic, 4) != 0)
      return protocol_error("bad magic (not a message header)");
    if (h.payload_bytes > capture::kMaxPayload)
      return protocol_error("message of " + std::to_string(h.payload_bytes) + " bytes");
    payload.resize(h.payload_bytes);
    s = read_exact(payload.data(), payload.size(), forever, &stop);
    if (stop.stop_requested()) return;
    if (!s.ok()) {
      child_gone("broke off in a message:");
      return;
    }
    switch (static_cast<capture::MsgType>(h.type)) {
      case capture::MsgType::kFrame: {
        Item it;
        auto f = make_frame(payload);
        if (f.ok())
          it.frame = std::move(*f);
        else
          it.status = f.status();
        push(std::move(it), stop);
        break;
      }
      case capture::MsgType::kEnd: {
        reap_child(1000);
        Item it;
        it.end = true;
        push(std::move(it), stop);
        return;
      }
      case capture::MsgType::kError: {
        std::uint32_t code = 0;
        if (payload.size() >= 4) std::memcpy(&code, payload.data(), 4);
        const std::string msg =
            payload.size() >= 4 ? std::string(payload.begin() + 4, payload.end()) : "";
        reap_child(1000);
        Item it;
        it.fatal = true;
        it.status = status_from_code(code, config_.name + ": " + msg);
        push(std::move(it), stop);
        return;
      }
      default:
        return protocol_error("unexpected message type " + std::to_string(h.type));
    }
  }
}

Result<FramePtr> FreenectSource::make_frame(const std::vector<std::uint8_t>& payload) {
  const std::int64_t index = next_index_++;
  capture::CaptureFrameHeader fh{};
  const std::size_t n = static_cast<std::size_t>(kWidth) * kHeight;
  if (payload.size() >= sizeof fh) std::memcpy(&fh, payload.data(), sizeof fh);
  if (payload.size() != sizeof fh + n * 5 || fh.width != static_cast<std::uint32_t>(kWidth) ||
      fh.height != static_cast<std::uint32_t>(kHeight))
    return Status::Corruption(config_.name + ": frame " + std::to_string(index) + " is " +
                              std::to_string(fh.width) + "x" + std::to_string(fh.height) + " in " +
                              std::to_string(payload.size()) + " bytes, not 640x480 depth + RGB");
  auto frame = std::make_shared<Frame>();
  frame->index = index;
  frame->time_us = fh.depth_time_us;
  frame->camera = registration_.colour_camera();
  frame->depth_mm.resize(n);
  frame->bgr.resize(n * 3);
  const std::uint8_t* depth_bytes = payload.data() + sizeof fh;
  if (fh.depth_format == static_cast<std::uint32_t>(capture::DepthFormat::kRegisteredMm)) {
    std::memcpy(frame->depth_mm.data(), depth_bytes, n * 2);
  } else if (fh.depth_format == static_cast<std::uint32_t>(capture::DepthFormat::kRaw11Bit)) {
    raw_.resize(n);
    std::memcpy(raw_.data(), depth_bytes, n * 2);
    // An 11-bit stream never exceeds 2047. A dump whose PGMs hold big-endian samples (the
    // netpbm convention; fakenect-record writes host order) shows up as values above that
    // which all fit once swapped: swap them. Anything else is not disparity.
    std::size_t above = 0, above_swapped = 0;
    for (std::uint16_t v : raw_) {
      above += v > 2047;
      above_swapped += static_cast<std::uint16_t>((v >> 8) | (v << 8)) > 2047;
    }
    if (above > 0) {
      if (above_swapped != 0)
        return Status::Corruption(config_.name + ": frame " + std::to_string(index) + ": " +
                                  std::to_string(above) +
                                  " depth samples above 2047 in either byte order: not Kinect "
                                  "11-bit disparity");
      for (auto& v : raw_) v = static_cast<std::uint16_t>((v >> 8) | (v << 8));
      ++byte_swapped_frames_;
    }
    registration_.apply_raw(raw_.data(), table_, frame->depth_mm.data());
  } else {
    return Status::Corruption(config_.name + ": frame " + std::to_string(index) +
                              " has unknown depth format " + std::to_string(fh.depth_format));
  }
  swap_red_blue(depth_bytes + n * 2, frame->bgr.data(), n);
  return FramePtr(std::move(frame));
}

Result<FramePtr> FreenectSource::next(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (dead_) return dead_status_;
    if (ended_)
      return Status::NotFound(config_.name + ": end of the dump after " +
                              std::to_string(delivered_) + " frames");
    Item it;
    {
      std::unique_lock lock(mu_);
      if (!cv_.wait_until(lock, deadline, [&] { return !queue_.empty(); }))
        return Status::Timeout(config_.name + ": no frame within " +
                               std::to_string(timeout.count()) + " ms");
      it = std::move(queue_.front());
      queue_.pop_front();
    }
    cv_.notify_all();
    if (it.end) {
      if (!config_.loop) {
        ended_ = true;
        continue;
      }
      stop_child();
      if (Status s = start_child(); !s.ok()) {
        dead_ = true;
        dead_status_ = s;
        return s;
      }
      continue;
    }
    if (it.fatal) {
      dead_ = true;
      dead_status_ = Status::Unavailable(config_.name + ": capture stopped (" +
                                         it.status.message() + "); reopen() starts it again");
      return it.status;
    }
    if (!it.frame) return it.status;
    ++delivered_;
    return it.frame;
  }
}

Status FreenectSource::reopen() {
  stop_child();
  return start_child();
}

pid_t FreenectSource::child_pid() const {
  std::lock_guard lock(mu_);
  return pid_;
}

std::int64_t FreenectSource::dropped_frames() const {
  std::lock_guard lock(mu_);
  return dropped_;
}

Result<std::unique_ptr<FrameSource>> open_kinect_source(const SourceOptions& options) {
  FreenectSource::Config c;
  c.name = "kinect";
  c.helper_binary = options.helper_binary;
  c.device_registration = true;
  auto s = FreenectSource::open(std::move(c));
  if (!s.ok()) return s.status();
  return std::unique_ptr<FrameSource>(std::move(*s));
}

Result<std::unique_ptr<FrameSource>> open_fakenect_source(const std::string& dir,
                                                          const SourceOptions& options) {
#ifdef HRI_FAKENECT_DIR
  FreenectSource::Config c;
  c.name = "fakenect:" + dir;
  c.replay = true;
  c.dump_dir = dir;
  c.library_dir = HRI_FAKENECT_DIR;
  c.helper_binary = options.helper_binary;
  c.loop = options.loop;
  auto s = FreenectSource::open(std::move(c));
  if (!s.ok()) return s.status();
  return std::unique_ptr<FrameSource>(std::move(*s));
#else
  (void)options;
  return Status::Unavailable("fakenect:" + dir +
                             ": this hri was built without libfreenect (HRI_WITH_FREENECT=OFF)");
#endif
}

}  // namespace hri
