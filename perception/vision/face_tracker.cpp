#include "perception/vision/face_tracker.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <optional>
#include <thread>

#include "perception/vision/vision_internal.h"

namespace hri {

using vision::overlap_small;
using vision::to_rect;

namespace {

struct Track {
  int id = 0;
  FaceBox box;
  double width_at_detection = 0;      // pixels
  double depth_m = 0;                 // the face's last depth (0: unknown), for depth_band_m
  double depth_at_detection = 0;      // metres, 0 unknown (rule (e))
  cv::Mat hist;                       // hue histogram, scaled to 0..255
  double initial_response = 1;        // mean weighted back-projection in the box at detection
  double anchor_u = 0, anchor_v = 0;  // (a): where the centre has been staying
  std::int64_t anchor_time_us = 0;
};

}  // namespace

struct FaceTracker::Impl {
  FaceTrackerOptions options;
  std::unique_ptr<FaceDetector> detector;
  std::vector<Track> tracks;
  int next_id = 1;
  int width = 0, height = 0;  // of the first frame
  std::int64_t last_detection_us = 0;
  int frames_since_detection = 0;
  bool detected_last = false;
  cv::Mat hsv, mask, backproject, skin_weight;  // scratch

  // async_detection: one frame at a time goes to the detector thread.
  struct Detection {
    std::shared_ptr<const Frame> frame;
    Result<std::vector<FaceCandidate>> faces = std::vector<FaceCandidate>{};
  };
  std::mutex mu;
  std::condition_variable cv_work;
  std::shared_ptr<const Frame> work;  // GUARDED_BY(mu): the frame to detect in
  std::optional<Detection> done;      // GUARDED_BY(mu): the last finished detection
  bool busy = false;                  // GUARDED_BY(mu): a frame is out for detection
  bool quit = false;                  // GUARDED_BY(mu)
  std::thread worker;

  ~Impl() {
    {
      std::lock_guard lock(mu);
      quit = true;
    }
    cv_work.notify_all();
    if (worker.joinable()) worker.join();
  }

  void detect_loop() {
    for (;;) {
      std::shared_ptr<const Frame> f;
      {
        std::unique_lock lock(mu);
        cv_work.wait(lock, [&] { return quit || work; });
        if (quit) return;
        f = std::move(work);
        work.reset();
      }
      auto faces = detector->detect(*f);
      std::lock_guard lock(mu);
      done = Detection{std::move(f), std::move(faces)};
      busy = false;
    }
  }

  const SkinModel& skin() const { return detector->skin_model(); }

  // HSV, validity mask and skin-weighted back-projection of `roi` (needs t.hist unless
  // `for_hist`). Leaves them in the scratch members.
  void prepare(const Frame& f, cv::Rect roi) {
    cv::cvtColor(vision::bgr_mat(f)(roi), hsv, cv::COLOR_BGR2HSV);
    cv::inRange(hsv, cv::Scalar(0, options.min_saturation, options.min_value),
                cv::Scalar(180, 256, 256), mask);
  }

  void back_project(const Frame& f, cv::Rect roi, const Track& t) {
    const int channels[] = {0};
    const float hue_range[] = {0, 180};
    const float* ranges[] = {hue_range};
    cv::calcBackProject(&hsv, 1, channels, t.hist, backproject, ranges);
    backproject &= mask;
    if (options.weight_by_skin) {
      skin_weight.create(roi.height, roi.width, CV_32F);
      const std::size_t stride = static_cast<std::size_t>(f.width()) * 3;
      const std::uint8_t* origin =
          f.bgr.data() + roi.y * stride + static_cast<std::size_t>(roi.x) * 3;
      skin().probability_map(origin, roi.width, roi.height, static_cast<int>(stride),
                             skin_weight.ptr<float>(0));
      const float scale = static_cast<float>(1.0 / std::max(1e-12, skin().max_probability()));
      for (int y = 0; y < roi.height; ++y) {
        std::uint8_t* b = backproject.ptr<std::uint8_t>(y);
        const float* w = skin_weight.ptr<float>(y);
        for (int x = 0; x < roi.width; ++x)
          b[x] = static_cast<std::uint8_t>(b[x] * std::min(1.0f, w[x] * scale));
      }
    }
    if (options.depth_band_m > 0 && t.depth_m > 0 && !f.depth_mm.empty()) {
      const auto near = static_cast<int>(std::lround((t.depth_m - options.depth_band_m) * 1000));
      const auto far = static_cast<int>(std::lround((t.depth_m + options.depth_band_m) * 1000));
      for (int y = 0; y < roi.height; ++y) {
        std::uint8_t* b = backproject.ptr<std::uint8_t>(y);
        for (int x = 0; x < roi.width; ++x) {
          const int d = f.depth_at(roi.x + x, roi.y + y);
          if (d != 0 && (d < near || d > far)) b[x] = 0;
        }
      }
    }
  }

  cv::Rect search_roi(const FaceBox& b) const {
    const double m = options.search_margin;
    cv::Rect r(static_cast<int>(b.x - m * b.w), static_cast<int>(b.y - m * b.h),
               static_cast<int>(b.w * (1 + 2 * m)), static_cast<int>(b.h * (1 + 2 * m)));
    return r & cv::Rect(0, 0, width, height);
  }

  Track start_track(const Frame& f, const FaceCandidate& c) {
    Track t;
    t.id = next_id++;
    t.box = c.box;
    t.width_at_detection = c.box.w;
    t.depth_m = t.depth_at_detection = c.depth_m;
    // The histogram comes from the inner 80% of the box, to leave out background at its edges.
    const cv::Rect box = to_rect(c.box) & cv::Rect(0, 0, width, height);
    const cv::Rect inner = vision::inner_rect(box, 0.8);
    prepare(f, inner);
    const int channels[] = {0};
    const int sizes[] = {options.hue_bins};
    const float hue_range[] = {0, 180};
    const float* ranges[] = {hue_range};
    cv::calcHist(&hsv, 1, channels, mask, t.hist, 1, sizes, ranges);
    cv::normalize(t.hist, t.hist, 0, 255, cv::NORM_MINMAX);
    back_project(f, inner, t);
    t.initial_response = std::max(1.0, cv::mean(backproject)[0]);
    t.anchor_u = c.box.x + c.box.w / 2;
    t.anchor_v = c.box.y + c.box.h / 2;
    t.anchor_time_us = f.time_us;
    return t;
  }

  FaceObservation observe(const Frame& f, const Track& t, bool detected, double response) const {
    FaceObservation o;
    o.track = t.id;
    o.box = t.box;
    o.detected = detected;
    const cv::Rect r = to_rect(t.box) & cv::Rect(0, 0, width, height);
    o.skin_fraction = vision::skin_fraction(skin(), f, r);
    o.depth_m = vision::median_depth_m(f, vision::inner_rect(r, 0.5));
    if (o.depth_m > 0)
      o.camera_position =
          f.camera.unproject(t.box.x + t.box.w / 2, t.box.y + t.box.h / 2, o.depth_m);
    const double skin_term = std::min(1.0, o.skin_fraction / (2 * options.min_skin_fraction));
    const double colour_term = detected ? 1.0 : std::min(1.0, response / t.initial_response);
    o.confidence = std::clamp(skin_term * colour_term, 0.0, 1.0);
    return o;
  }

  // One CAMSHIFT step; false when the track is lost.
  bool follow(const Frame& f, Track& t, FaceObservation* out) {
    const cv::Rect roi = search_roi(t.box);
    if (roi.width < 4 || roi.height < 4) return false;
    prepare(f, roi);
    back_project(f, roi, t);
    cv::Rect window = to_rect(t.box) - roi.tl();
    window &= cv::Rect(0, 0, roi.width, roi.height);
    if (window.area() <= 0) return false;
    cv::CamShift(backproject, window,
                 cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 10, 1));
    if (window.area() <= 0) return false;
    const double response =
        cv::mean(backproject(window & cv::Rect(0, 0, roi.width, roi.height)))[0];
    // CAMSHIFT's window follows the colour blob; keep the detection's aspect ratio around its
    // centre so the box stays a face box.
    const double cu = roi.x + window.x + window.width / 2.0;
    const double cv_ = roi.y + window.y + window.height / 2.0;
    const double w = window.width, h = w * (t.box.h / std::max(1.0, t.box.w));
    t.box = {cu - w / 2, cv_ - h / 2, w, h};
    // (d) size and image.
    const double g = options.max_growth;
    if (w > g * t.width_at_detection || w < t.width_at_detection / g) return false;
    const cv::Rect inside = to_rect(t.box) & cv::Rect(0, 0, width, height);
    if (inside.area() < 0.5 * t.box.w * t.box.h) return false;
    // (a) stationary.
    if (std::hypot(cu - t.anchor_u, cv_ - t.anchor_v) > options.stationary_px) {
      t.anchor_u = cu;
      t.anchor_v = cv_;
      t.anchor_time_us = f.time_us;
    } else if ((f.time_us - t.anchor_time_us) / 1e6 >= options.stationary_seconds) {
      return false;
    }
    *out = observe(f, t, false, response);
    // A reading far from the face's last depth is what lies behind a turning head, not the face:
    // the track keeps its depth, and (e) waits for a reading of the face.
    const bool face_depth =
        out->depth_m > 0 && (t.depth_m <= 0 || options.depth_band_m <= 0 ||
                             std::abs(out->depth_m - t.depth_m) <= options.depth_band_m);
    if (face_depth) t.depth_m = out->depth_m;
    // (e) size for its depth.
    if (options.depth_growth > 0 && face_depth && t.depth_at_detection > 0) {
      const double expected = t.width_at_detection * t.depth_at_detection / out->depth_m;
      if (w > options.depth_growth * expected) return false;
    }
    // (b) skin, (c) depth.
    if (out->skin_fraction < options.min_skin_fraction) return false;
    const auto& d = options.detector;
    if (out->depth_m <= 0) return !d.reject_missing_depth;
    return out->depth_m >= d.min_depth_m && out->depth_m <= d.max_depth_m;
  }

  // async_detection: hands a copy of `f` to the detector thread unless it is busy.
  void submit(const Frame& f) {
    {
      std::lock_guard lock(mu);
      if (busy) return;
      busy = true;
      work = std::make_shared<const Frame>(f);
    }
    if (!worker.joinable()) worker = std::thread([this] { detect_loop(); });
    cv_work.notify_one();
    last_detection_us = f.time_us;
    frames_since_detection = 0;
  }

  // async_detection: the faces of a finished detection that no track covers start tracks on
  // the frame they were found in and are followed onto `f`.
  Status merge_detection(const Frame& f, std::vector<FaceObservation>* out) {
    std::optional<Detection> d;
    {
      std::lock_guard lock(mu);
      d.swap(done);
    }
    if (!d) return Status::Ok();
    if (!d->faces.ok()) return d->faces.status();
    detected_last = true;
    for (const auto& c : *d->faces) {
      bool known = false;
      for (const auto& t : tracks) known = known || overlap_small(t.box, c.box) >= 0.3;
      if (known) continue;
      Track t = start_track(*d->frame, c);
      FaceObservation o;  // the detection's frame is an earlier one: follow it onto this one
      if (!follow(f, t, &o)) continue;
      tracks.push_back(std::move(t));
      out->push_back(o);
    }
    return Status::Ok();
  }

  Result<std::vector<FaceObservation>> process(const Frame& f) {
    if (Status s = vision::check_frame(f); !s.ok()) return s;
    if (width == 0) {
      width = f.width();
      height = f.height();
    } else if (f.width() != width || f.height() != height) {
      return Status::InvalidArgument("face tracker: frame " + std::to_string(f.index) + " is " +
                                     std::to_string(f.width()) + "x" + std::to_string(f.height()) +
                                     ", earlier frames were " + std::to_string(width) + "x" +
                                     std::to_string(height));
    }
    std::vector<FaceObservation> out;
    bool lost = false;
    std::vector<Track> kept;
    for (auto& t : tracks) {
      FaceObservation o;
      if (follow(f, t, &o)) {
        kept.push_back(std::move(t));
        out.push_back(o);
      } else {
        lost = true;
      }
    }
    tracks = std::move(kept);
    ++frames_since_detection;
    const bool due =
        (f.time_us - last_detection_us) / 1e6 >= options.redetect_seconds ||
        (options.redetect_frames > 0 && frames_since_detection >= options.redetect_frames);
    detected_last = false;
    if (options.async_detection) {
      if (Status s = merge_detection(f, &out); !s.ok()) return s;
      if (tracks.empty() || lost || due) submit(f);
      return out;
    }
    if (tracks.empty() || lost || due) {
      auto faces = detector->detect(f);
      if (!faces.ok()) return faces.status();
      detected_last = true;
      last_detection_us = f.time_us;
      frames_since_detection = 0;
      for (const auto& c : *faces) {
        bool known = false;
        for (const auto& t : tracks) known = known || overlap_small(t.box, c.box) >= 0.3;
        if (known) continue;
        tracks.push_back(start_track(f, c));
        out.push_back(observe(f, tracks.back(), true, 0));
      }
    }
    return out;
  }
};

FaceTracker::FaceTracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FaceTracker::~FaceTracker() = default;

Result<std::unique_ptr<FaceTracker>> FaceTracker::create(const FaceTrackerOptions& options) {
  if (options.hue_bins < 2 || options.hue_bins > 180)
    return Status::InvalidArgument("face tracker: hue_bins must be 2..180");
  if (options.max_growth <= 1.0)
    return Status::InvalidArgument("face tracker: max_growth must be > 1");
  if (options.depth_growth != 0 && options.depth_growth <= 1.0)
    return Status::InvalidArgument("face tracker: depth_growth must be 0 (off) or > 1");
  if (options.depth_band_m < 0)
    return Status::InvalidArgument("face tracker: depth_band_m must be >= 0 (0: off)");
  auto d = FaceDetector::create(options.detector);
  if (!d.ok()) return d.status();
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->detector = std::move(d.value());
  return std::unique_ptr<FaceTracker>(new FaceTracker(std::move(impl)));
}

Result<std::vector<FaceObservation>> FaceTracker::process(const Frame& frame) {
  return impl_->process(frame);
}
bool FaceTracker::last_frame_detected() const { return impl_->detected_last; }
const SkinModel& FaceTracker::skin_model() const { return impl_->skin(); }

}  // namespace hri
