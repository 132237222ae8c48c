#include "perception/identity/identity_stage.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <opencv2/core.hpp>
#include <set>

#include "perception/identity/face_identity.h"
#include "perception/vision/image_io.h"
#include "storage/events/people_events.h"

namespace hri {

namespace {

struct Gathering {  // crops of one person's current face track, towards one decision
  std::string face_id;
  std::int64_t started_us = 0;
  std::vector<FaceTemplate> templates;
};

struct Capture {
  std::string person_id;
  int count = 0;
  std::int64_t timeout_us = 0;
  std::int64_t start_us = -1;
  size_t most_in_view = 0;  // people in view at once, for the error when nobody was chosen
  std::vector<StorableFace> faces;
  std::promise<Result<std::vector<StorableFace>>> promise;
};

// The face box grown a little (the recogniser aligns by the eyes inside it), clipped to the image.
cv::Rect crop_rect(const FaceBox& b, int width, int height) {
  const double m = 0.1;
  int x0 = static_cast<int>(b.x - m * b.w), y0 = static_cast<int>(b.y - m * b.h);
  int x1 = static_cast<int>(b.x + (1 + m) * b.w), y1 = static_cast<int>(b.y + (1 + m) * b.h);
  x0 = std::clamp(x0, 0, width);
  y0 = std::clamp(y0, 0, height);
  x1 = std::clamp(x1, 0, width);
  y1 = std::clamp(y1, 0, height);
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

}  // namespace

namespace {
StorableFace storable(const EncodedFace& face) {
  StorableFace out;
  out.template_text = encode_template(face.face);
  out.template_version = face.face.version;
  std::vector<std::uint8_t> png;
  if (!face.aligned.empty() && vision::encode_png(face.aligned, png))
    out.png.assign(png.begin(), png.end());
  // ORL-sized crops (92 px wide) and larger are full quality; a face far away is less.
  out.quality = std::clamp(face.box.width / 92.0, 0.0, 1.0);
  return out;
}
}  // namespace

Result<StorableFace> encode_upload(std::string_view bytes, const IdentityOptions& options) {
  static std::mutex mu;
  static std::unique_ptr<FaceIdentifier> id;
  std::lock_guard l(mu);
  if (!id) {
    auto made = FaceIdentifier::create(options);
    if (!made.ok()) return made.status().with_context("face recogniser");
    id = std::move(made).value();
  }
  auto f = id->encode_image(bytes);
  if (!f.ok()) return f.status();
  return storable(*f);
}

struct IdentityStage::Impl {
  IdentityStageOptions options;
  std::unique_ptr<FaceIdentifier> id;    // its const methods are thread-safe, set_gallery too
  std::mutex set_gallery_mu;             // one set_gallery at a time (identify does not wait)
  std::atomic<bool> gallery_set{false};  // set_gallery has returned at least once

  mutable std::mutex mu;
  std::map<std::string, std::string> person_user;  // GUARDED_BY(mu)
  std::set<std::string> in_view;                   // GUARDED_BY(mu)
  std::vector<std::unique_ptr<Capture>> captures;  // GUARDED_BY(mu)
  Stats stats;                                     // GUARDED_BY(mu)
  size_t gallery_templates = 0;                    // GUARDED_BY(mu)

  // Perception thread only.
  std::map<std::string, Gathering> gathering;     // person → crops towards a decision
  std::map<std::string, std::string> decided;     // person → face track last decided on
  std::map<std::string, std::int64_t> last_face;  // person → frame time of the last face

  std::optional<EncodedFace> encode(const Frame& frame, const FaceBox& box) {
    if (box.w < options.min_face_px || box.h < options.min_face_px) {
      std::lock_guard l(mu);
      ++stats.refused_crops;
      return std::nullopt;
    }
    const cv::Mat bgr(frame.height(), frame.width(), CV_8UC3,
                      const_cast<std::uint8_t*>(frame.bgr.data()));
    const cv::Rect r = crop_rect(box, frame.width(), frame.height());
    if (r.width <= 0 || r.height <= 0) return std::nullopt;
    const auto t0 = std::chrono::steady_clock::now();
    auto enc = id->encode_crop(bgr(r).clone());
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::lock_guard l(mu);
    if (!enc.ok()) {
      ++stats.refused_crops;
      return std::nullopt;
    }
    ++stats.crops;
    stats.encode_ms += (ms - stats.encode_ms) / static_cast<double>(stats.crops);
    return std::move(enc).value();
  }
};

IdentityStage::IdentityStage(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
IdentityStage::~IdentityStage() {
  std::lock_guard l(impl_->mu);
  for (auto& c : impl_->captures)
    c->promise.set_value(Status::Unavailable("perception stopped before the capture ended"));
}

Result<std::unique_ptr<IdentityStage>> IdentityStage::create(const IdentityStageOptions& options) {
  if (options.crops < 1) return Status::InvalidArgument("identity crops must be >= 1");
  if (!(options.window_s > 0)) return Status::InvalidArgument("identity window_s must be > 0");
  auto id = FaceIdentifier::create(options.recogniser);
  if (!id.ok()) return id.status().with_context("face identification");
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->id = std::move(id).value();
  return std::unique_ptr<IdentityStage>(new IdentityStage(std::move(impl)));
}

void IdentityStage::set_gallery(std::vector<GalleryEntry> gallery) {
  size_t n = 0;
  for (const auto& g : gallery) n += g.templates.size();
  {
    std::lock_guard g(impl_->set_gallery_mu);
    impl_->id->set_gallery(std::move(gallery));  // frames go on being identified meanwhile
  }
  impl_->gallery_set = true;
  std::lock_guard l(impl_->mu);
  impl_->gallery_templates = n;
}

size_t IdentityStage::gallery_templates() const {
  std::lock_guard l(impl_->mu);
  return impl_->gallery_templates;
}

void IdentityStage::set_identity(const std::string& person_id, const std::string& user_id) {
  std::lock_guard l(impl_->mu);
  if (user_id.empty())
    impl_->person_user.erase(person_id);
  else
    impl_->person_user[person_id] = user_id;
}

std::string IdentityStage::user_of(const std::string& person_id) const {
  std::lock_guard l(impl_->mu);
  auto it = impl_->person_user.find(person_id);
  return it == impl_->person_user.end() ? "" : it->second;
}

std::string IdentityStage::sole_user() const {
  std::lock_guard l(impl_->mu);
  if (impl_->in_view.size() != 1) return "";
  auto it = impl_->person_user.find(*impl_->in_view.begin());
  return it == impl_->person_user.end() ? "" : it->second;
}

IdentityStage::Stats IdentityStage::stats() const {
  std::lock_guard l(impl_->mu);
  return impl_->stats;
}

Result<StorableFace> IdentityStage::encode_image(std::string_view bytes) const {
  auto f = impl_->id->encode_image(bytes);
  if (!f.ok()) return f.status();
  return storable(*f);
}

std::future<Result<std::vector<StorableFace>>> IdentityStage::capture(const std::string& person_id,
                                                                      int count, double timeout_s) {
  auto c = std::make_unique<Capture>();
  c->person_id = person_id;
  c->count = std::max(1, count);
  c->timeout_us = static_cast<std::int64_t>(std::max(0.1, timeout_s) * 1e6);
  auto f = c->promise.get_future();
  std::lock_guard l(impl_->mu);
  impl_->captures.push_back(std::move(c));
  return f;
}

std::vector<Event> IdentityStage::process(const Frame& frame,
                                          const std::map<std::string, PersonState>& people) {
  Impl& m = *impl_;
  std::vector<Event> out;
  {
    std::lock_guard l(m.mu);
    m.in_view.clear();
    for (const auto& [pid, p] : people) m.in_view.insert(pid);
    for (auto it = m.person_user.begin(); it != m.person_user.end();)
      it = people.count(it->first) ? std::next(it) : m.person_user.erase(it);
  }
  for (auto it = m.gathering.begin(); it != m.gathering.end();)
    it = people.count(it->first) ? std::next(it) : m.gathering.erase(it);
  for (auto it = m.decided.begin(); it != m.decided.end();)
    it = people.count(it->first) ? std::next(it) : m.decided.erase(it);
  for (auto it = m.last_face.begin(); it != m.last_face.end();)
    it = people.count(it->first) ? std::next(it) : m.last_face.erase(it);

  // Learning-mode captures first: they want every usable crop.
  std::vector<Capture*> wanting;
  {
    std::lock_guard l(m.mu);
    for (auto& c : m.captures) wanting.push_back(c.get());
  }
  for (Capture* c : wanting) {
    if (c->start_us < 0) c->start_us = frame.time_us;
    c->most_in_view = std::max(c->most_in_view, people.size());
    const PersonState* who = nullptr;
    if (auto it = people.find(c->person_id); it != people.end()) who = &it->second;
    if (!who && people.size() == 1) who = &people.begin()->second;
    if (who && who->face_visible)
      if (auto enc = m.encode(frame, who->box)) c->faces.push_back(storable(*enc));
  }
  {
    std::lock_guard l(m.mu);
    for (auto it = m.captures.begin(); it != m.captures.end();) {
      Capture& c = **it;
      const bool full = static_cast<int>(c.faces.size()) >= c.count;
      const bool late = frame.time_us - c.start_us >= c.timeout_us;
      if (!full && !late) {
        ++it;
        continue;
      }
      if (full)
        c.promise.set_value(std::move(c.faces));
      else if (c.faces.empty() && c.most_in_view > 1)
        c.promise.set_value(Status::NotFound(
            std::to_string(c.most_in_view) +
            " people were in view and none was identified as this person: ask the others to "
            "step aside, or let the robot identify this person first"));
      else if (c.faces.empty())
        c.promise.set_value(
            Status::NotFound("no face of the person was in view during the capture"));
      else
        c.promise.set_value(Status::Unavailable(
            "only " + std::to_string(c.faces.size()) + " of " + std::to_string(c.count) +
            " face crops came in time; ask the person to face the camera"));
      it = m.captures.erase(it);
    }
  }

  for (const auto& [pid, p] : people) {
    if (!p.face_visible) continue;
    const std::int64_t last = m.last_face.count(pid) ? m.last_face[pid] : 0;
    m.last_face[pid] = frame.time_us;
    auto dec = m.decided.find(pid);
    const bool new_track = dec == m.decided.end() || dec->second != p.face_id;
    const bool was_gone = last == 0 || frame.time_us - last >= static_cast<std::int64_t>(
                                                                   m.options.reappear_gap_s * 1e6);
    auto g = m.gathering.find(pid);
    if (g == m.gathering.end()) {
      if (!new_track) continue;
      if (dec != m.decided.end() && !was_gone) {
        dec->second = p.face_id;  // the track flickered: still the same person
        continue;
      }
      g = m.gathering.emplace(pid, Gathering{p.face_id, frame.time_us, {}}).first;
    }
    if (static_cast<int>(g->second.templates.size()) < std::max(1, m.options.crops))
      if (auto enc = m.encode(frame, p.box)) g->second.templates.push_back(std::move(enc->face));
    const bool enough = static_cast<int>(g->second.templates.size()) >= m.options.crops;
    const bool timed_out =
        frame.time_us - g->second.started_us >= static_cast<std::int64_t>(m.options.window_s * 1e6);
    if (!enough && !(timed_out && !g->second.templates.empty())) {
      if (timed_out) g->second.started_us = frame.time_us;  // nothing usable yet: keep trying
      continue;
    }
    // Not against the empty gallery of a server that has not handed its gallery over yet.
    if (m.options.wait_for_gallery && !m.gallery_set.load()) continue;
    const IdentityDecision d = m.id->identify(g->second.templates, p.height_m);
    UserIdentified ui;
    ui.person_id = pid;
    ui.face_id = p.face_id;
    ui.height_m = p.height_m;
    ui.score = std::clamp(d.score, 0.0, 1.0);
    ui.faces = static_cast<int>(g->second.templates.size());
    ui.method = (d.how == IdentifiedBy::kFaceAndHeight) ? "face+height" : "face";
    ui.status = d.how == IdentifiedBy::kAmbiguous ? "ambiguous"
                : d.how == IdentifiedBy::kUnknown ? "unknown"
                                                  : "identified";
    if (ui.status == "identified") ui.user_id = d.user_id;
    for (const auto& c : d.candidates) {
      if (ui.candidates.size() >= 5) break;
      ui.candidates.push_back({c.user_id, std::clamp(c.score, 0.0, 1.0), 0.0});
    }
    Event e;
    e.type = kUserIdentified;
    e.occurred_at = frame.time_us;
    if (!ui.user_id.empty()) e.user_id = ui.user_id;
    e.payload = ui;
    out.push_back(std::move(e));
    set_identity(pid, ui.user_id);
    m.decided[pid] = g->second.face_id;
    m.gathering.erase(g);
    std::lock_guard l(m.mu);
    ++m.stats.decisions;
  }
  return out;
}

}  // namespace hri
