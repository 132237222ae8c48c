// Probability related scores and decision-level fusion (thesis 6.2.4.2): each mode scores the
// instances of a class (6.4 speech, 6.5 hand postures, 6.6 motion gestures; pointing 5.6 and
// attention 6.2 come from fusion/selection.h), the scores are normalised per mode, and combined
// by the weighted sum 6.7. A unique maximum decides the class; candidates within the tie margin
// of the best are ambiguous. Pure functions.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fusion/command_table.h"
#include "fusion/word_map.h"  // InterpretedWord
#include "fusion/world.h"
#include "storage/events/hands_events.h"

namespace hri {

using Scores = std::map<std::string, double>;  // instance → PRS

// One mode's raw scores for one class, with its 6.7 weight.
struct ModeScores {
  std::string mode;  // speech | pointing | attention | posture | motion
  double weight = 0;
  Scores raw;
};

struct ClassCandidate {
  std::string value;
  double prs = 0;                       // 6.7
  std::map<std::string, double> modes;  // normalised PRS per mode (only modes that scored it)
};

struct ClassDecision {
  std::vector<ClassCandidate> candidates;  // PRS > 0, best first (ties by value)
  std::string value;                       // the decided instance, "" when none or tied
  bool decided = false;
  std::vector<std::string> tied;  // the instances within the tie margin of the best (ambiguous)
  std::map<std::string, double> weights;  // mode → weight used
  bool empty() const { return candidates.empty(); }
  bool ambiguous() const { return !decided && tied.size() > 1; }
  nlohmann::json to_json(size_t max_candidates = 8) const;
};

// p / Σ p over the instances; all zeros when the sum is 0.
Scores normalise(const Scores& raw);

// 6.7: Σ_j w_j · p̄(i, m_j), then the decision: unique maximum (the runner-up more than
// `tie_margin` below) or the tied set. `restrict_to` (when non-empty) keeps only those instances.
ClassDecision combine(const std::vector<ModeScores>& modes, double tie_margin,
                      const std::vector<std::string>& restrict_to = {});

// 6.4: p_speech(o) = w_c · colour(o) + w_t · type(o) + w_r · region(o), where colour(o) is the
// confidence of a spoken colour word equal to o's colour (0 otherwise), type(o) of a spoken type
// word equal to o's type (or its plural), region(o) of a spoken region word naming o's place or
// the surface it is on ("floor" for an object on the floor). Objects no word matches get 0.
//
// Beyond 6.4, the spatial words the thesis's speech-only subjects used for identical objects
// ("the cup at the right of the table", 6.3.2.1): with `speaker` (the person's position, room
// metres) known, + w_s · side(o), where side(o) ranks o among the objects the other words
// describe equally well (the best-scoring group) by its bearing as the speaker sees the group:
// "left" gives the leftmost 1, the rightmost 0 and those between in proportion, times the word's
// confidence; "right" the reverse. Without a speaker, or with a group of one, the side words
// count for nothing: a robot does not know whose left is meant.
Scores speech_object_prs(const std::vector<InterpretedWord>& words, const WorldState& world,
                         const CommandTable& table, const Point3* speaker = nullptr);
// The side words of speech_object_prs: "left" and "right".
bool is_side_word(std::string_view w);

// Whether a word names an object attribute in this world (a type, its plural, or a colour).
bool is_object_word(std::string_view w, const WorldState& world);

// Speech scores of actions: for each action the best mean confidence of one of its phrases found
// in order in `words` (consecutive words); also the indices of the words that matched.
Scores speech_action_prs(const std::vector<InterpretedWord>& words, const CommandTable& table);
// Speech scores of directions and of named places: the word's confidence.
Scores speech_direction_prs(const std::vector<InterpretedWord>& words, const CommandTable& table);
Scores speech_place_prs(const std::vector<InterpretedWord>& words, const WorldState& world);

// 6.5: p(shape_i) = min_k(score_k) / score_i over the matched templates (chamfer scores, lower is
// better); one value per template name (its best variant).
Scores posture_prs(const std::vector<PostureTemplateScore>& scores);
// 6.6: p(motion_i) = #StateTrans(i) / #AllStates(i), as the recogniser reports it per candidate.
Scores motion_prs(const std::vector<MotionCandidateScore>& candidates);

// Maps gesture-name scores to the action / direction they mean (CommandTable::gesture); a
// meaning reached by several gestures keeps the best score.
Scores gesture_actions(const Scores& gestures, const CommandTable& table);
Scores gesture_directions(const Scores& gestures, const CommandTable& table);

}  // namespace hri
