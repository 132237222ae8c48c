#include "perception/emotion/emotion_stage.h"

#include <algorithm>
#include <cmath>

namespace hri::emotion {
namespace {

std::int64_t to_us(double s) { return static_cast<std::int64_t>(std::llround(s * 1e6)); }

}  // namespace

EmotionStage::EmotionStage(Classifier model, StageOptions options)
    : model_(std::move(model)), options_(std::move(options)) {}

void EmotionStage::decide_candidates(Person& p) {
  const std::int64_t window_us = to_us(options_.sampling.window_s);
  const std::int64_t step_us = std::max<std::int64_t>(1, to_us(options_.sampling.step_s));
  const int n = static_cast<int>(p.times.size());
  if (n < 2 || p.next_candidate_us + window_us > p.times.back()) return;
  // The frame time: the mean interval of the frames before the first candidate, then kept, so
  // every candidate's energy is on one scale.
  if (p.dt_s <= 0) p.dt_s = static_cast<double>(p.times.back() - p.times.front()) / (n - 1) / 1e6;
  const double dt = p.dt_s;
  const int half = std::max(1, static_cast<int>(std::lround(options_.sampling.window_s / dt)));
  while (p.next_candidate_us + window_us <= p.times.back()) {
    // The frame nearest the candidate time: its motion window is complete now.
    const auto it = std::lower_bound(p.times.begin(), p.times.end(), p.next_candidate_us);
    int i = static_cast<int>(it - p.times.begin());
    if (i > 0 &&
        (i == n || p.next_candidate_us - p.times[i - 1] < p.times[i] - p.next_candidate_us))
      --i;
    Candidate c;
    c.at_us = p.times[i];
    c.energy = motion_energy(p.bodies, i, dt, half);
    c.decision = model_.predict(frame_features(p.bodies, i, dt, half, p.shapes[i]));
    p.candidates.push_back(c);
    ++candidates_;
    p.next_candidate_us += step_us;
  }
  // Frames no future candidate's window reaches, and candidates older than the vote's window.
  const std::int64_t keep_from = p.next_candidate_us - 2 * window_us;
  std::size_t drop = 0;
  while (drop + 1 < p.times.size() && p.times[drop] < keep_from) ++drop;
  p.times.erase(p.times.begin(), p.times.begin() + static_cast<std::ptrdiff_t>(drop));
  p.bodies.erase(p.bodies.begin(), p.bodies.begin() + static_cast<std::ptrdiff_t>(drop));
  p.shapes.erase(p.shapes.begin(), p.shapes.begin() + static_cast<std::ptrdiff_t>(drop));
  const std::int64_t vote_from = p.times.back() - to_us(options_.smooth_s);
  std::erase_if(p.candidates, [&](const Candidate& c) { return c.at_us < vote_from; });
}

std::optional<StageEstimate> EmotionStage::push(const StageFrame& f) {
  ++frames_;
  // People not seen for a while are forgotten (the tracker lost them).
  std::erase_if(people_, [&](const auto& kv) {
    return kv.first != f.person_id && !kv.second.times.empty() &&
           f.at_us - kv.second.times.back() > to_us(options_.forget_s);
  });
  Person& p = people_[f.person_id];
  if (!p.times.empty()) {
    if (f.at_us <= p.times.back()) {
      ++stale_;
      return std::nullopt;
    }
    if (f.at_us - p.times.back() > to_us(options_.forget_s)) p = Person{};
  }
  if (p.times.empty()) p.next_candidate_us = f.at_us;
  p.times.push_back(f.at_us);
  p.bodies.push_back(f.body);
  p.shapes.push_back(hand_shape_of(f.left_posture, f.right_posture));
  decide_candidates(p);

  if (p.emitted && f.at_us - p.last_emit_us < to_us(options_.emit_every_s)) return std::nullopt;
  StageEstimate e;
  e.person_id = f.person_id;
  e.at_us = f.at_us;
  e.window_s = options_.smooth_s;
  const auto& classes = model_.classes();
  if (auto ruled = apply_hand_rules(options_.hand_rules, f.left_posture, f.right_posture)) {
    e.label = *ruled;
    e.decided_by = "hand_rule";
    for (const auto& c : classes) e.scores[c] = c == *ruled ? 1.0 : 0.0;
  } else {
    if (static_cast<int>(p.candidates.size()) < options_.min_candidates) return std::nullopt;
    std::vector<double> energy;
    for (const auto& c : p.candidates) energy.push_back(c.energy);
    std::vector<int> decisions;
    for (int k : select_expressive(energy, options_.sampling.keep_fraction))
      decisions.push_back(p.candidates[k].decision);
    const int best = vote(decisions, static_cast<int>(classes.size()));
    if (best < 0) return std::nullopt;
    e.label = classes[best];
    e.frames = static_cast<int>(decisions.size());
    for (std::size_t c = 0; c < classes.size(); ++c)
      e.scores[classes[c]] =
          static_cast<double>(std::count(decisions.begin(), decisions.end(), static_cast<int>(c))) /
          static_cast<double>(decisions.size());
  }
  p.emitted = true;
  p.last_emit_us = f.at_us;
  return e;
}

}  // namespace hri::emotion
