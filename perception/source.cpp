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

namespace {

// A source whose device may come and go: holds the opened source when there is one.
class RetryingSource : public FrameSource {
 public:
  RetryingSource(std::string spec, SourceOptions options, std::string why)
      : spec_(std::move(spec)), options_(std::move(options)), why_(std::move(why)) {}

  std::string name() const override { return spec_; }
  Mode mode() const override { return inner_ ? inner_->mode() : Mode::kLive; }
  bool paced() const override { return inner_ ? inner_->paced() : true; }
  Result<FramePtr> next(std::chrono::milliseconds timeout) override {
    if (inner_) return inner_->next(timeout);
    return Status::Unavailable(why_);
  }
  Status reopen() override {
    if (inner_) return inner_->reopen();
    auto r = open_source(spec_, options_);
    if (!r.ok()) {
      why_ = r.status().message();
      return r.status();
    }
    inner_ = std::move(*r);
    return Status::Ok();
  }
  std::int64_t dropped_frames() const override { return inner_ ? inner_->dropped_frames() : 0; }
  std::vector<AudioClip> take_audio() override {
    return inner_ ? inner_->take_audio() : std::vector<AudioClip>{};
  }
  void observe(const Event& e) override {
    if (inner_) inner_->observe(e);
  }

 private:
  std::string spec_;
  SourceOptions options_;
  std::string why_;
  std::unique_ptr<FrameSource> inner_;
};

}  // namespace

Result<std::unique_ptr<FrameSource>> open_source_retrying(const std::string& spec,
                                                          const SourceOptions& options) {
  auto r = open_source(spec, options);
  if (r.ok() || r.status().code() != Status::Code::kUnavailable) return r;
  return std::unique_ptr<FrameSource>(
      std::make_unique<RetryingSource>(spec, options, r.status().message()));
}

}  // namespace hri
