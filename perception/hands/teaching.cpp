#include "perception/hands/teaching.h"

#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"
#include "perception/vision/image_io.h"

namespace hri {
namespace {

double path_length(const std::vector<TimedPosition>& t) {
  double len = 0;
  for (size_t i = 1; i < t.size(); ++i) len += norm(t[i].position_m - t[i - 1].position_m);
  return len;
}

}  // namespace

Result<FramePtr> decode_frame(std::string_view colour, std::string_view depth,
                              const CameraModel& camera) {
  const cv::Mat c = vision::decode_image(colour, vision::ImageMode::kColour);
  if (c.empty()) return Status::InvalidArgument("the colour image is not a PNG or JPEG", "/colour");
  const cv::Mat d = vision::decode_image(depth, vision::ImageMode::kUnchanged);
  if (d.empty() || d.type() != CV_16UC1)
    return Status::InvalidArgument("the depth image is not a 16-bit single-channel PNG", "/depth");
  if (c.cols != camera.width || c.rows != camera.height || d.cols != camera.width ||
      d.rows != camera.height)
    return Status::InvalidArgument(
        "the images must be " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
        " (colour " + std::to_string(c.cols) + "x" + std::to_string(c.rows) + ", depth " +
        std::to_string(d.cols) + "x" + std::to_string(d.rows) + ")");
  auto f = std::make_shared<Frame>();
  f->camera = camera;
  f->time_us = now_micros();
  f->bgr.assign(c.data, c.data + c.total() * 3);
  f->depth_mm.resize(d.total());
  for (int r = 0; r < d.rows; ++r) {
    const auto* row = d.ptr<std::uint16_t>(r);
    std::copy(row, row + d.cols, f->depth_mm.begin() + static_cast<std::ptrdiff_t>(r) * d.cols);
  }
  return FramePtr(std::move(f));
}

Result<PostureTemplate> posture_template_from_frames(
    const std::vector<FramePtr>& frames, const std::vector<std::optional<HandObservation>>& hands,
    const std::string& name, const std::string& variant, const std::string& owner,
    const TeachingOptions& options) {
  if (!hands.empty() && hands.size() != frames.size())
    return Status::InvalidArgument("a hand position is given for some frames but not all");
  std::vector<std::vector<std::uint8_t>> shapes;
  std::string last_problem = "no frame given";
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = *frames[i];
    std::optional<HandObservation> h = hands.empty() ? std::nullopt : hands[i];
    if (!h) {
      auto d = detect_hand_by_depth(f, options.depth);
      if (!d.ok()) return d.status().with_context("frame " + std::to_string(i));
      if (!d->found) {
        last_problem = "frame " + std::to_string(i) + " has nothing near enough to be a hand";
        continue;
      }
      h = HandObservation{d->u, d->v, d->depth_m};
    }
    auto s = extract_posture_shape(f, *h, options.posture);
    if (!s.ok()) return s.status().with_context("frame " + std::to_string(i));
    if (!s->found) {
      last_problem = "frame " + std::to_string(i) + ": no hand region at the hand's position";
      continue;
    }
    shapes.push_back(std::move(s->shape.edges));
  }
  if (shapes.empty())
    return Status::InvalidArgument("no hand found in the demonstration (" + last_problem + ")");
  return medoid_posture_template(shapes, name, variant, owner);
}

Result<std::vector<FramePtr>> read_recorded_frames(const std::string& dir, int max_frames) {
  SourceOptions so;
  so.realtime = false;
  auto src = open_recorded_source(dir, so);
  if (!src.ok()) return src.status();
  // A long recording is not held whole: a bounded even sample of its frames.
  EvenSample<FramePtr> sample(max_frames);
  while (true) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) {
      if (f.status().code() == Status::Code::kNotFound) break;  // played through
      return f.status().with_context("recording " + dir);
    }
    sample.offer(std::move(*f));
  }
  if (sample.seen() == 0) return Status::InvalidArgument("recording " + dir + " has no frames");
  return sample.take();
}

std::vector<TimedPosition> moving_trajectory(const std::array<std::vector<TimedPosition>, 2>& t) {
  const double l0 = path_length(t[0]), l1 = path_length(t[1]);
  if (l0 <= 0 && l1 <= 0) return {};
  return l1 >= l0 ? t[1] : t[0];
}

Result<std::vector<TimedPosition>> hand_trajectory_from_recording(const std::string& dir,
                                                                  const TeachingOptions& options) {
  SourceOptions so;
  so.realtime = false;
  auto src = open_recorded_source(dir, so);
  if (!src.ok()) return src.status();
  auto faces = FaceTracker::create();
  if (!faces.ok()) return faces.status();
  auto tracker = HandTracker::create(options.tracker, 1);
  if (!tracker.ok()) return tracker.status();
  std::array<std::vector<TimedPosition>, 2> traj;
  bool face_seen = false;
  while (true) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) {
      if (f.status().code() == Status::Code::kNotFound) break;
      return f.status().with_context("recording " + dir);
    }
    const Frame& frame = **f;
    auto obs = (*faces)->process(frame);
    if (!obs.ok()) return obs.status().with_context("recording " + dir);
    HandTrackerInput in;
    if (!obs->empty()) {
      // The nearest face is the demonstrator's.
      const FaceObservation* best = &obs->front();
      for (const auto& o : *obs)
        if (o.depth_m > 0 && (best->depth_m <= 0 || o.depth_m < best->depth_m)) best = &o;
      in.face = PixelBox{best->box.x, best->box.y, best->box.w, best->box.h};
      if (best->depth_m > 0) in.head_camera_m = best->camera_position;
      face_seen = true;
    }
    if (!face_seen) continue;
    auto hands = (*tracker)->update(frame, in);
    if (!hands.ok()) return hands.status().with_context("recording " + dir);
    for (int side = 0; side < 2; ++side) {
      const HandState& h = (*hands)[side];
      if (h.tracked) traj[side].push_back({frame.time_us, camera_to_gesture_frame(h.camera_m)});
    }
  }
  if (!face_seen)
    return Status::InvalidArgument("recording " + dir + ": no face was found, so no hands either");
  auto t = moving_trajectory(traj);
  if (t.empty()) return Status::InvalidArgument("recording " + dir + ": no hand moved");
  return t;
}

}  // namespace hri
