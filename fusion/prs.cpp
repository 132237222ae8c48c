#include "fusion/prs.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hri {

namespace {

bool type_matches(std::string_view word, const std::string& type) {
  if (type.empty()) return false;
  if (word == type) return true;
  return word.size() == type.size() + 1 && word.back() == 's' &&
         word.substr(0, type.size()) == type;
}

bool region_matches(std::string_view word, const WorldObject& o) {
  if (word == "floor") return o.position.z < 0.05;
  if (o.place.empty()) return false;
  // "table" names table1, table2, … as well as a place called "table".
  return o.place == word || (o.place.size() > word.size() && o.place.rfind(word, 0) == 0 &&
                             std::isdigit(static_cast<unsigned char>(o.place[word.size()])));
}

// The best confidence of a word satisfying `pred`, 0 when none.
template <typename Pred>
double best_confidence(const std::vector<InterpretedWord>& words, Pred pred) {
  double best = 0;
  for (const auto& w : words)
    if (pred(w.text)) best = std::max(best, w.confidence);
  return best;
}

}  // namespace

nlohmann::json ClassDecision::to_json(size_t max_candidates) const {
  nlohmann::json c = nlohmann::json::array();
  for (size_t i = 0; i < candidates.size() && i < max_candidates; ++i) {
    const auto& k = candidates[i];
    c.push_back({{"value", k.value}, {"prs", k.prs}, {"modes", k.modes}});
  }
  nlohmann::json j = {
      {"value", value}, {"decided", decided}, {"candidates", c}, {"weights", weights}};
  if (ambiguous()) j["ambiguous"] = tied;
  return j;
}

Scores normalise(const Scores& raw) {
  double sum = 0;
  for (const auto& [k, v] : raw) sum += std::max(0.0, v);
  Scores out;
  for (const auto& [k, v] : raw) out[k] = sum > 0 ? std::max(0.0, v) / sum : 0.0;
  return out;
}

ClassDecision combine(const std::vector<ModeScores>& modes, double tie_margin,
                      const std::vector<std::string>& restrict_to) {
  auto allowed = [&](const std::string& v) {
    return restrict_to.empty() ||
           std::find(restrict_to.begin(), restrict_to.end(), v) != restrict_to.end();
  };
  ClassDecision d;
  std::map<std::string, ClassCandidate> acc;
  for (const auto& m : modes) {
    Scores raw;
    for (const auto& [k, v] : m.raw)
      if (allowed(k)) raw[k] = v;
    const Scores n = normalise(raw);
    bool any = false;
    for (const auto& [k, v] : n) {
      if (v <= 0) continue;
      any = true;
      ClassCandidate& c = acc[k];
      c.value = k;
      c.prs += m.weight * v;
      c.modes[m.mode] = v;
    }
    if (any) d.weights[m.mode] = m.weight;
  }
  for (auto& [k, c] : acc)
    if (c.prs > 0) d.candidates.push_back(std::move(c));
  std::sort(d.candidates.begin(), d.candidates.end(), [](const auto& a, const auto& b) {
    if (a.prs != b.prs) return a.prs > b.prs;
    return a.value < b.value;
  });
  if (d.candidates.empty()) return d;
  const double best = d.candidates.front().prs;
  for (const auto& c : d.candidates)
    if (best - c.prs <= tie_margin + 1e-12) d.tied.push_back(c.value);
  if (d.tied.size() == 1) {
    d.decided = true;
    d.value = d.tied.front();
  }
  return d;
}

bool is_object_word(std::string_view w, const WorldState& world) {
  for (const auto& [id, o] : world.objects())
    if (type_matches(w, o.type) || (!o.colour.empty() && w == o.colour)) return true;
  return false;
}

bool is_side_word(std::string_view w) { return w == "left" || w == "right"; }

Scores speech_object_prs(const std::vector<InterpretedWord>& words, const WorldState& world,
                         const CommandTable& table, const Point3* speaker) {
  const SpeechWeights& sw = table.speech_weights();
  Scores out;
  for (const auto& [id, o] : world.objects()) {
    const double colour =
        o.colour.empty()
            ? 0.0
            : best_confidence(words, [&](const std::string& t) { return t == o.colour; });
    const double type =
        best_confidence(words, [&](const std::string& t) { return type_matches(t, o.type); });
    const double region = best_confidence(
        words, [&](const std::string& t) { return table.is_region(t) && region_matches(t, o); });
    const double p = sw.colour * colour + sw.type * type + sw.region * region;
    if (p > 0) out[id] = p;
  }
  const double left = best_confidence(words, [](const std::string& t) { return t == "left"; });
  const double right = best_confidence(words, [](const std::string& t) { return t == "right"; });
  if (!speaker || (left <= 0 && right <= 0) || sw.side <= 0 || out.size() < 2) return out;

  // The group the other words describe best, and its centre as the speaker sees it.
  double best = 0;
  for (const auto& [id, p] : out) best = std::max(best, p);
  std::vector<std::pair<std::string, const WorldObject*>> group;
  double cx = 0, cy = 0;
  for (const auto& [id, p] : out)
    if (p >= best - 1e-9) {
      const WorldObject* o = world.object(id);
      group.emplace_back(id, o);
      cx += o->position.x;
      cy += o->position.y;
    }
  if (group.size() < 2) return out;
  cx /= group.size();
  cy /= group.size();
  const double fx = cx - speaker->x, fy = cy - speaker->y;
  if (std::hypot(fx, fy) < 0.2) return out;  // standing in the group: no left or right
  // Bearing from the line of sight, counter-clockwise (z up): larger is further left.
  std::vector<std::pair<double, std::string>> bearing;
  for (const auto& [id, o] : group) {
    const double ox = o->position.x - speaker->x, oy = o->position.y - speaker->y;
    bearing.emplace_back(std::atan2(fx * oy - fy * ox, fx * ox + fy * oy), id);
  }
  std::sort(bearing.begin(), bearing.end());  // rightmost first
  const double n = static_cast<double>(bearing.size() - 1);
  for (size_t i = 0; i < bearing.size(); ++i) {
    const double leftness = static_cast<double>(i) / n;
    out[bearing[i].second] += sw.side * (left * leftness + right * (1 - leftness));
  }
  return out;
}

Scores speech_action_prs(const std::vector<InterpretedWord>& words, const CommandTable& table) {
  Scores out;
  for (const auto& a : table.actions()) {
    double best = 0;
    for (const auto& ph : a.phrases) {
      if (ph.empty() || ph.size() > words.size()) continue;
      for (size_t i = 0; i + ph.size() <= words.size(); ++i) {
        bool match = true;
        double sum = 0;
        for (size_t k = 0; k < ph.size() && match; ++k) {
          match = words[i + k].text == ph[k];
          sum += words[i + k].confidence;
        }
        // A longer phrase that matches is better evidence than one of its words alone: score it
        // by its mean confidence plus a small bonus per extra word.
        if (match) best = std::max(best, sum / ph.size() * (1.0 + 0.05 * (ph.size() - 1)));
      }
    }
    if (best > 0) out[a.name] = std::min(1.0, best);
  }
  return out;
}

Scores speech_direction_prs(const std::vector<InterpretedWord>& words, const CommandTable& table) {
  Scores out;
  for (const auto& w : words)
    if (table.is_direction(w.text)) out[w.text] = std::max(out[w.text], w.confidence);
  return out;
}

Scores speech_place_prs(const std::vector<InterpretedWord>& words, const WorldState& world) {
  Scores out;
  for (const auto& w : words)
    if (world.place(w.text)) out[w.text] = std::max(out[w.text], w.confidence);
  return out;
}

Scores posture_prs(const std::vector<PostureTemplateScore>& scores) {
  double min_score = std::numeric_limits<double>::infinity();
  for (const auto& s : scores)
    if (s.score > 0) min_score = std::min(min_score, s.score);
  Scores out;
  for (const auto& s : scores) {
    const double p = s.score > 0 ? min_score / s.score : (s.score == 0 ? 1.0 : 0.0);
    out[s.name] = std::max(out[s.name], p);
  }
  return out;
}

Scores motion_prs(const std::vector<MotionCandidateScore>& candidates) {
  Scores out;
  for (const auto& c : candidates) out[c.name] = std::max(out[c.name], std::clamp(c.prs, 0.0, 1.0));
  return out;
}

namespace {

// The best score per meaning: `field` picks the action or direction a gesture means.
Scores gesture_meanings(const Scores& gestures, const CommandTable& table,
                        std::string GestureMeaning::*field) {
  Scores out;
  for (const auto& [name, p] : gestures) {
    const GestureMeaning* m = table.gesture(name);
    if (!m || (m->*field).empty()) continue;
    out[m->*field] = std::max(out[m->*field], p);
  }
  return out;
}

}  // namespace

Scores gesture_actions(const Scores& gestures, const CommandTable& table) {
  return gesture_meanings(gestures, table, &GestureMeaning::action);
}

Scores gesture_directions(const Scores& gestures, const CommandTable& table) {
  return gesture_meanings(gestures, table, &GestureMeaning::direction);
}

}  // namespace hri
