// Typed payloads of the Speech issue's event types (DESIGN "Events and who owns them"):
// speech.utterance (the words as the recogniser heard them), robot.say (a sentence the robot
// speaks; written by fusion's dialogue reducers) and the profile facet it learns,
// profile.word_map. Schemas: schema/<type>.v1.json.
//
// Times are µs of world time (DESIGN "Time"): a word's start and end are the utterance's start
// plus the recogniser's offsets, computed by the producer. The recogniser never applies word maps:
// `words` is what was heard; fusion maps it (fusion/word_map.h), so a changed map never changes
// the log.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/event.h"

namespace hri {

inline constexpr char kSpeechUtterance[] = "speech.utterance";
inline constexpr char kRobotSay[] = "robot.say";
inline constexpr char kProfileWordMap[] = "profile.word_map";

struct SpokenWordEvent {
  std::string text;           // lower case, as in the recogniser's dictionary ("cup", "pick")
  double confidence = 0;      // 0..1, the recogniser's posterior-style confidence
  Micros start = 0, end = 0;  // world time
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SpokenWordEvent, text, confidence, start, end)

struct SpeechUtterance {
  std::vector<SpokenWordEvent> words;     // accepted words, in time order (personal)
  std::vector<SpokenWordEvent> rejected;  // hypothesised but under the confidence threshold
  Micros start = 0, end = 0;              // the audio's first and last sample
  std::string source;                     // microphone | simulator | upload | file | external
  std::string mode;                       // domain (the generated grammar) | general (free speech)
  std::string recogniser;  // "pocketsphinx 5prealpha en-us", or what an external one says
  std::string vocabulary;  // id of the domain vocabulary decoded with ("" for general/external)
  std::string person_id;   // the tracked person speaking, when known
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SpeechUtterance, words, rejected, start, end,
                                                source, mode, recogniser, vocabulary, person_id)

struct RobotSay {
  std::string text;   // the sentence
  std::string kind;   // question | confirmation | status | greeting | other
  std::string voice;  // espeak-ng voice ("" = the configured default)
  int rate_wpm = 0;   // 0 = the configured default
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(RobotSay, text, kind, voice, rate_wpm)

// One entry of a person's word map (the envelope's user_id): "set" maps `heard` to `intended`
// (replacing an earlier mapping of `heard`), "remove" drops the mapping of `heard`, "clear" drops
// them all. `count` and `of` say how often `heard` stood for `intended` in training.
struct ProfileWordMap {
  std::string op;  // set | remove | clear
  std::string heard, intended;
  int count = 0, of = 0;
  std::string trained_from;  // prompts | api | dialogue
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ProfileWordMap, op, heard, intended, count, of,
                                                trained_from)

}  // namespace hri
