#include "perception/sources/record_command.h"

#include <signal.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>

#include "perception/source.h"
#include "perception/sources/recording.h"

namespace hri {
namespace {

volatile std::sig_atomic_t g_stop_signal = 0;

void on_signal(int sig) { g_stop_signal = sig; }

constexpr char kRecordUsage[] =
    "usage: hri record --source SPEC --out DIR [--frames N | --seconds S] [--fast]\n"
    "  SPEC: kinect, fakenect:DIR, recorded:DIR or sim:SCENARIO; --fast: do not pace finite\n"
    "  sources in real time\n";

int usage(const std::string& why) {
  std::fprintf(stderr, "hri record: %s\n%s", why.c_str(), kRecordUsage);
  return 2;
}

}  // namespace

int record_command(const std::vector<std::string>& args) {
  std::string spec, out;
  long long max_frames = -1;
  double max_seconds = -1;
  SourceOptions options;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--fast") {
      options.realtime = false;
      continue;
    }
    if (a != "--source" && a != "--out" && a != "--frames" && a != "--seconds")
      return usage("unknown option '" + a + "'");
    if (i + 1 >= args.size()) return usage(a + " needs a value");
    const std::string& v = args[++i];
    char* end = nullptr;
    if (a == "--source") {
      spec = v;
    } else if (a == "--out") {
      out = v;
    } else if (a == "--frames") {
      max_frames = std::strtoll(v.c_str(), &end, 10);
      if (*end || max_frames <= 0) return usage("--frames takes a positive whole number");
    } else {
      max_seconds = std::strtod(v.c_str(), &end);
      if (*end || !(max_seconds > 0)) return usage("--seconds takes a positive number");
    }
  }
  if (spec.empty() || out.empty()) return usage("--source and --out are required");
  if (max_frames > 0 && max_seconds > 0) return usage("give --frames or --seconds, not both");

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  auto source = open_source(spec, options);
  if (!source.ok()) {
    std::fprintf(stderr, "hri record: %s\n", source.status().to_string().c_str());
    return 1;
  }
  auto writer = RecordingWriter::open(out, spec);
  if (!writer.ok()) {
    std::fprintf(stderr, "hri record: %s\n", writer.status().to_string().c_str());
    return 1;
  }
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  auto last_progress = start;
  long long skipped = 0;
  int rc = 0;
  const char* stopped_by = "the end of the source";
  for (;;) {
    if (g_stop_signal) {
      stopped_by = g_stop_signal == SIGINT ? "SIGINT" : "SIGTERM";
      break;
    }
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (max_seconds > 0 && elapsed >= max_seconds) {
      stopped_by = "--seconds";
      break;
    }
    if (max_frames > 0 && (*writer)->frames() >= max_frames) {
      stopped_by = "--frames";
      break;
    }
    auto f = (*source)->next(std::chrono::milliseconds(200));
    if (f.ok()) {
      if (Status s = (*writer)->add(**f); !s.ok()) {
        std::fprintf(stderr, "hri record: %s\n", s.to_string().c_str());
        rc = 1;
        break;
      }
    } else {
      const Status& s = f.status();
      if (s.code() == Status::Code::kTimeout) {
        // a stall: keep waiting (the loop checks signals and limits)
      } else if (s.code() == Status::Code::kNotFound) {
        break;
      } else if (s.code() == Status::Code::kCorruption ||
                 s.code() == Status::Code::kInvalidArgument) {
        ++skipped;
        std::fprintf(stderr, "hri record: skipped a bad frame: %s\n", s.to_string().c_str());
      } else {
        if (g_stop_signal) continue;  // the signal also reached the capture child
        std::fprintf(stderr, "hri record: %s\n", s.to_string().c_str());
        rc = 1;
        break;
      }
    }
    const auto now = Clock::now();
    if (now - last_progress >= std::chrono::seconds(1)) {
      last_progress = now;
      const double t = std::chrono::duration<double>(now - start).count();
      std::fprintf(stderr, "record: %lld frames in %.1f s (%.1f fps) -> %s\n",
                   static_cast<long long>((*writer)->frames()), t, (*writer)->frames() / t,
                   out.c_str());
    }
  }
  if (Status s = (*writer)->close(); !s.ok()) {
    std::fprintf(stderr, "hri record: %s\n", s.to_string().c_str());
    rc = 1;
  }
  std::printf("recorded %lld frames to %s (stopped by %s; %lld bad frames skipped)\n",
              static_cast<long long>((*writer)->frames()), out.c_str(), stopped_by, skipped);
  return rc;
}

}  // namespace hri
