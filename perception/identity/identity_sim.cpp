#include "perception/identity/identity_sim.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "perception/pipeline.h"
#include "perception/sim/scenario.h"
#include "perception/sim/sim_source.h"
#include "storage/events/people_events.h"

namespace hri {

namespace {

using json = nlohmann::json;

json scene(const std::string& id, double height, const std::string& skin, double duration_s,
           double leave_at, double back_after) {
  json p = {{"id", id},           {"height_m", height},
            {"skin", skin},       {"shirt", "green"},
            {"trousers", "navy"}, {"start", {{"x", 2.3}, {"y", 0.0}, {"facing_deg", 180}}}};
  json script = json::array();
  if (leave_at > 0) {
    script.push_back({{"person", id},
                      {"t", leave_at},
                      {"action", "walk_to"},
                      {"x", 2.3},
                      {"y", 4.0},
                      {"face", "keep"}});
    script.push_back({{"person", id},
                      {"t", leave_at + back_after},
                      {"action", "walk_to"},
                      {"x", 2.3},
                      {"y", 0.0},
                      {"face", "camera"}});
  }
  return {{"format", "hri-scenario/1"},
          {"duration_s", duration_s},
          {"start_time_us", 1700000000000000},
          {"people", json::array({p})},
          {"script", script}};
}

std::vector<FaceTemplate> templates_of(const std::vector<StorableFace>& faces) {
  std::vector<FaceTemplate> out;
  for (const auto& f : faces)
    if (auto t = decode_template(f.template_text); t.ok()) out.push_back(std::move(*t));
  return out;
}

}  // namespace

Result<SimPlay> play_identity_scene(const std::string& id, double height, const std::string& skin,
                                    double duration_s, std::vector<GalleryEntry> gallery,
                                    int capture, std::uint64_t seed, double leave_at,
                                    double back_after, double late_gallery_s) {
  const bool late = late_gallery_s >= 0;
  auto scenario =
      sim::parse_scenario(scene(id, height, skin, duration_s, leave_at, back_after).dump(), id);
  if (!scenario.ok()) return scenario.status();
  SourceOptions so;
  so.realtime = late;
  so.fast_speech = true;
  so.seed = seed;
  MemorySink sink;
  PerceptionOptions o;
  o.identity.enabled = true;
  o.identity.wait_for_gallery = late;
  o.hands.enabled = false;
  o.attention.enabled = false;
  o.presence.id_seed = seed;
  auto p = Perception::create(
      std::make_unique<sim::SimSource>(std::move(*scenario), so, "sim:" + id), sink, o);
  if (!p.ok()) return p.status();
  IdentityStage* stage = (*p)->identity();
  if (!late) stage->set_gallery(std::move(gallery));
  std::future<Result<std::vector<StorableFace>>> fut;
  if (capture > 0) fut = stage->capture("", capture, std::min(2.5, duration_s - 0.5));
  (*p)->start();
  if (late) {
    std::this_thread::sleep_for(std::chrono::duration<double>(late_gallery_s));
    stage->set_gallery(std::move(gallery));
  }
  const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(2);
  while (!(*p)->finished() && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  (*p)->stop();
  SimPlay out;
  out.events = sink.take();
  if (capture > 0) {
    if (fut.wait_for(std::chrono::seconds(1)) != std::future_status::ready)
      return Status::Unavailable("the learning-mode capture did not finish with the scene");
    auto got = fut.get();
    if (!got.ok()) return got.status().with_context("capturing " + id);
    out.captured = std::move(*got);
  }
  return out;
}

Result<SimIdentityResult> eval_identity_sim(std::vector<SimIdentityTrial> trials,
                                            std::uint64_t seed) {
  if (trials.empty())
    trials = {{1.55, 1.80, "light"},        {1.60, 1.85, "medium"}, {1.62, 1.75, "dark"},
              {1.70, 1.90, "light_medium"}, {1.58, 1.72, "medium"}, {1.65, 1.65, "medium"},
              {1.75, 1.75, "dark"}};
  SimIdentityResult r;
  std::uint64_t s = seed * 1000;
  for (const auto& t : trials) {
    auto a = play_identity_scene("a", t.height_a, t.skin, 3, {}, 3, ++s);
    if (!a.ok()) return a.status();
    auto b = play_identity_scene("b", t.height_b, t.skin, 3, {}, 3, ++s);
    if (!b.ok()) return b.status();
    std::vector<FaceTemplate> faces = templates_of(a->captured);
    for (auto& f : templates_of(b->captured)) faces.push_back(std::move(f));
    const std::vector<GalleryEntry> gallery = {{"u-a", t.height_a, faces},
                                               {"u-b", t.height_b, faces}};
    const bool same = std::abs(t.height_a - t.height_b) < 0.12;  // 2 × the height tolerance
    for (const auto& [who, height] : {std::pair{"a", t.height_a}, std::pair{"b", t.height_b}}) {
      auto probe = play_identity_scene(who, height, t.skin, 3, gallery, 0, ++s);
      if (!probe.ok()) return probe.status();
      UserIdentified d;
      bool found = false;
      for (const auto& e : probe->events)
        if (e.type == kUserIdentified && !found) {
          d = e.payload.get<UserIdentified>();
          found = true;
        }
      ++r.probes;
      const std::string want = std::string("u-") + who;
      std::string outcome = "none";
      if (found) {
        if (same) {
          ++r.expected_ambiguous;
          if (d.status == "ambiguous" && d.candidates.size() == 2) ++r.ambiguous;
        } else {
          ++r.expected_height;
          if (d.user_id == want && d.method == "face+height") ++r.height_decided;
        }
        if (!d.user_id.empty() && d.user_id != want) ++r.wrong;
        outcome = d.status + "/" + d.method + (d.user_id.empty() ? "" : "/" + d.user_id);
      } else {
        ++(same ? r.expected_ambiguous : r.expected_height);
      }
      r.rows.push_back({{"heights", {t.height_a, t.height_b}},
                        {"skin", t.skin},
                        {"probe", want},
                        {"measured_height_m", found ? d.height_m : 0.0},
                        {"outcome", outcome}});
    }
  }
  return r;
}

}  // namespace hri
