// Per-person word mapping (thesis 6.2.1, Figure 6-2): the recogniser reports each word W_i it
// heard with a confidence p_i and a time t_i; interpreting an utterance keeps the words of the
// keyword vocabulary, replaces words a person's recogniser output consistently gets wrong by the
// keyword that person meant ("cop" → "cup"), and ignores everything else ("please", "thanks").
// The log keeps what was heard (speech.utterance); maps live in the profile.word_map facet and are
// applied only here, so replaying a log after a map changed stays exact (DESIGN "Folders").
//
// Three parts:
// - Learning (pure functions): from a training session's (prompt words, heard words) pairs,
//   align each pair and propose profile.word_map "set" entries (learn_word_map).
// - Applying (pure): apply_word_map / apply_word_maps turn heard words into interpreted words.
// - The projection `word_maps` (WordMaps): folds profile.word_map per user and serves the maps.
// Plus evaluate_word_map, the keyword accuracy without and with a map learned on other trials.
//
// Words are compared after normalize_word (lower case, a dictionary variant marker such as
// "read(2)" stripped). Every function here is deterministic: the same input gives the same output
// in the same order (maps are ordered by heard word).
//
// Thread: the free functions are pure and may be called from any thread. WordMaps follows the
// Reducer contract: one thread applies; const methods may be called by that thread or under the
// reducer host's lock.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "storage/events/reducer.h"
#include "storage/events/speech_events.h"

namespace hri {

// ---- Keywords ---------------------------------------------------------------------------------

// One class of the command vocabulary (thesis Table 6-1 and 6.2.4.1: actions, objects, places,
// directions; plus the colours, demonstratives, yes/no and digits the issue lists).
struct KeywordClass {
  std::string name;                // "actions", "object_types", ...
  std::vector<std::string> words;  // lower case, single words ("pick", "up", not "pick up")
};

// The default keyword classes. The command vocabulary is another issue's; until it lands callers
// pass their own set, or this one.
const std::vector<KeywordClass>& default_keyword_classes();
// Every word of default_keyword_classes().
std::set<std::string> default_keywords();

// Lower case; a trailing "(N)" pronunciation-variant marker removed ("Read(2)" → "read").
std::string normalize_word(std::string_view word);
// The words of a sentence, normalised: runs of letters, digits and apostrophes.
std::vector<std::string> split_words(std::string_view sentence);

// ---- Maps -------------------------------------------------------------------------------------

struct WordMapEntry {
  std::string intended;      // the keyword the heard word stands for
  int count = 0, of = 0;     // training: heard stood for intended `count` times of `of` heard
  std::string trained_from;  // prompts | api | dialogue | generic
  std::int64_t seq = 0;      // the profile.word_map event that set it (0 for the generic table)
  Micros at = 0;             // its occurred_at
};
using WordMap = std::map<std::string, WordMapEntry>;  // heard word → entry

// The generic table's file format, "hri-word-map/1":
//   {"format": "hri-word-map/1", "description": "...",
//    "entries": [{"heard": "cop", "intended": "cup", "why": "..."}, ...]}
// heard and intended are non-empty single words (stored normalised), heard != intended, each
// heard word at most once; "why" is documentation and is not kept. `name` is used in errors.
Result<WordMap> parse_word_map_table(std::string_view text, std::string_view name);
// The table compiled in from fusion/models/word_map_generic.json (see fusion/models/README.md).
// Throws std::logic_error if the embedded file does not parse (a build defect).
const WordMap& builtin_generic_word_map();

// ---- Alignment --------------------------------------------------------------------------------

enum class AlignOp {
  kMatch,       // prompt word heard as itself
  kSubstitute,  // prompt word heard as another word
  kDelete,      // prompt word not heard at all (heard = -1)
  kInsert,      // heard word that stands for no prompt word (prompt = -1)
};
std::string_view to_string(AlignOp op);

struct WordAlignment {
  AlignOp op = AlignOp::kMatch;
  int prompt = -1;  // index into the prompt words, -1 for kInsert
  int heard = -1;   // index into the heard words, -1 for kDelete
};

// 1 - edit distance / longer length over the letters of a and b (1 = equal, 0 = nothing shared).
double word_similarity(std::string_view a, std::string_view b);

// A minimum-edit (Levenshtein over words: substitution, insertion, deletion, each cost 1)
// alignment of `heard` against `prompt`, in order. Among alignments with the fewest edits, the one
// whose aligned pairs have the largest total word_similarity wins, so "the cup" heard as "cop"
// aligns cop with cup (and deletes "the"), not with "the". Remaining ties: substitution before
// deletion before insertion, scanning from the end.
std::vector<WordAlignment> align_words(const std::vector<std::string>& prompt,
                                       const std::vector<std::string>& heard);

// ---- Learning ---------------------------------------------------------------------------------

// One prompt read aloud in training: what the person was asked to say, and what was heard.
struct TrainingPair {
  std::vector<std::string> prompt;     // words (normalised by the learner)
  std::vector<SpokenWordEvent> heard;  // the recogniser's accepted words, in time order
};
// The heard words as SpokenWordEvents with confidence 1 and no times (for callers that only have
// text, such as the speech eval).
std::vector<SpokenWordEvent> spoken_words(const std::vector<std::string>& words);

// Whether a heard word that is itself a keyword may be mapped to another keyword. With the
// domain grammar the recogniser can only answer vocabulary words, so a person's "cup" often comes
// out as another keyword ("up"). Mapping up → cup is right for that person only if they never
// mean "up" itself: a map is applied to every occurrence, so if training ever heard "up" standing
// for "up" (as in "pick up"), mapping it would break each real "up" to fix some "cup"s; the share
// test alone would still allow that when most occurrences were wrong. kWhenNeverCorrect is that
// guard.
enum class KeywordRemap {
  kNever,             // keywords are never remapped
  kWhenNeverCorrect,  // only when training never heard the keyword standing for itself
  kAlways,            // like any other word (share and count tests only)
};

struct WordMapLearnOptions {
  int min_count = 2;       // heard stood for the keyword at least this many times
  double min_share = 0.6;  // ... and in at least this share of heard's occurrences
  KeywordRemap keyword_remap = KeywordRemap::kWhenNeverCorrect;
  double min_confidence = 0;  // heard words below this confidence are aligned but not counted
  bool clear_first = false;   // begin with a "clear" entry: retraining replaces the whole map
  std::string trained_from = "prompts";  // the entries' trained_from
};

// How one heard word was counted over the training set.
struct HeardWordCount {
  std::string heard;
  int of = 0;                            // counted occurrences of heard
  std::map<std::string, int> stood_for;  // intended word → times ("" = inserted, stood for none)
};

// The learner's account of one training pair.
struct TrainingPairReport {
  std::vector<std::string> prompt, heard;  // normalised
  std::vector<WordAlignment> alignment;
  int keywords = 0;      // keyword occurrences in the prompt
  int right_raw = 0;     // of them, heard right with no map
  int right_mapped = 0;  // of them, right after applying the learned map (no generic table)
};

struct WordMapLearning {
  // The profile.word_map payloads to append for the person, in order: a "clear" first when
  // clear_first, then one "set" per learned mapping, ordered by heard word.
  std::vector<ProfileWordMap> entries;
  std::vector<HeardWordCount> counts;  // every counted heard word, ordered by heard
  std::vector<TrainingPairReport> pairs;
  int keywords = 0, right_raw = 0, right_mapped = 0;  // totals over pairs
  // {"entries": [...], "counts": [{heard, of, stood_for: {w: n}}],
  //  "pairs": [{prompt, heard, alignment: [{op, prompt, heard}], keywords, right_raw,
  //             right_mapped}], "keywords", "right_raw", "right_mapped",
  //  "accuracy_raw", "accuracy_mapped"}   (accuracies null when there are no keywords)
  nlohmann::json to_json() const;
};

// Aligns each pair, counts what every heard word stood for and proposes heard → intended when
// intended is a keyword, heard differs from it, count >= min_count, count / of >= min_share,
// and keyword_remap allows it for a heard word that is itself a keyword. When a heard word stood
// for several keywords, the most frequent is proposed (ties: alphabetical). InvalidArgument for
// bad options (min_count < 1, min_share outside (0, 1]).
Result<WordMapLearning> learn_word_map(const std::vector<TrainingPair>& pairs,
                                       const std::set<std::string>& keywords,
                                       const WordMapLearnOptions& options = {});

// The map a sequence of profile.word_map payloads gives, starting from an empty map (what the
// projection folds for one person; seq and at stay 0).
WordMap word_map_from_entries(const std::vector<ProfileWordMap>& entries);

// ---- Applying ---------------------------------------------------------------------------------

struct InterpretedWord {
  std::string text;         // a keyword
  std::string mapped_from;  // the heard word when a map changed it, "" when heard as is
  std::string map;          // "person" | "generic" when mapped, "" otherwise
  double confidence = 0;    // the heard word's
  Micros start = 0, end = 0;
  int heard = -1;  // index into the heard words
};

struct Interpretation {
  std::vector<InterpretedWord> words;    // in heard order
  std::vector<SpokenWordEvent> ignored;  // heard words that are neither keywords nor mapped
  int mapped = 0;                        // how many of `words` a map changed
  nlohmann::json to_json() const;        // {"words": [...], "ignored": [...], "mapped": n}
};

// Interprets heard words for one person. For each word, in order: the person's map, when it has
// the word and its intended word is a keyword (the person's map may remap a keyword: it was
// learned under KeywordRemap's guard); else the word itself if it is a keyword; else the generic
// table, when it has the word and its intended word is a keyword (the generic table never
// overrides a keyword that was heard); else the word is ignored. A map entry whose intended word
// is not in `keywords` (the vocabulary changed) is passed over. Confidences and times are kept.
// `person` may be null (unknown people: the generic table alone); pass an empty `generic` for none.
Interpretation apply_word_maps(const std::vector<SpokenWordEvent>& words, const WordMap* person,
                               const WordMap& generic, const std::set<std::string>& keywords);
// One map alone (no generic table); it is treated as the person's.
Interpretation apply_word_map(const std::vector<SpokenWordEvent>& words, const WordMap& map,
                              const std::set<std::string>& keywords);
// The interpreted texts only.
std::vector<std::string> interpreted_texts(const Interpretation& interpretation);

// ---- The projection ---------------------------------------------------------------------------

// Folds profile.word_map per user in log order: "set" maps heard → intended (replacing an earlier
// mapping of heard), "remove" drops heard's mapping, "clear" drops the person's map; user.erased
// drops the person's map. A set without heard or intended, heard == intended, or an event without
// a user_id changes nothing and is counted in `ignored`. The generic table is configuration, not
// state: it is served in the snapshot but restore() keeps the instance's own.
class WordMaps final : public Reducer {
 public:
  WordMaps();  // with builtin_generic_word_map()
  explicit WordMaps(WordMap generic);

  std::string_view name() const override { return "word_maps"; }
  void apply(const Event& e, std::vector<Event>* out) override;
  // {"users": {uid: {"entries": [{heard, intended, count, of, trained_from, seq, at}]}},
  //  "generic": {"entries": [{heard, intended}]}, "changes": n, "ignored": n}
  nlohmann::json snapshot() const override;
  Status restore(const nlohmann::json& snapshot) override;

  // True when `e` is an event this projection folds.
  static bool folds(const Event& e);

  // The person's map; an empty map for a person with none.
  const WordMap& map_for(const std::string& user_id) const;
  const WordMap& generic() const { return generic_; }
  const std::map<std::string, WordMap>& users() const { return users_; }
  // One person's part of the snapshot ({"entries": [...]}, empty for a person with none).
  nlohmann::json user_json(const std::string& user_id) const;
  // apply_word_maps with the person's map (none for "" or an unknown person) and the generic table.
  Interpretation interpret(const std::string& user_id, const std::vector<SpokenWordEvent>& words,
                           const std::set<std::string>& keywords) const;

  std::int64_t changes() const { return changes_; }
  std::int64_t ignored() const { return ignored_; }

 private:
  WordMap generic_;
  std::map<std::string, WordMap> users_;
  std::int64_t changes_ = 0;
  std::int64_t ignored_ = 0;
};

// ---- Evaluation -------------------------------------------------------------------------------

// One sentence trial: the prompt's words and what the recogniser heard (text only).
struct WordTrial {
  std::vector<std::string> prompt;
  std::vector<std::string> heard;
};

struct KeywordAccuracy {
  int keywords = 0;      // keyword occurrences in the prompts
  int right_raw = 0;     // recognised with no map
  int right_mapped = 0;  // recognised with the map
  double raw() const { return keywords ? double(right_raw) / keywords : 0.0; }
  double mapped() const { return keywords ? double(right_mapped) / keywords : 0.0; }
};

// The keywords of `prompt` that `interpreted` got right: the prompt's keyword sequence aligned
// (align_words) with the interpreted words, counting the matches, so order matters and each
// interpreted word answers at most one prompt keyword.
int keywords_right(const std::vector<std::string>& prompt,
                   const std::vector<std::string>& interpreted,
                   const std::set<std::string>& keywords);

struct WordMapEvaluation {
  WordMapLearning learning;  // what was learned from the training trials (and its report)
  KeywordAccuracy train;     // on the training trials themselves (optimistic)
  KeywordAccuracy test;      // on the held-out trials: the figure to report
  // {"learned": [{heard, intended, count, of}], "train": {keywords, right_raw, right_mapped,
  //  raw, mapped}, "test": {...}}
  nlohmann::json to_json() const;
};

// Learns a map from `train` and measures keyword accuracy on `train` and `test`, raw (heard
// words, keywords kept, no map) and mapped (the learned map, then `generic` when given). A keyword
// is a prompt word in `keywords`; it is right when the interpreted words contain it, order-aligned
// (keywords_right). InvalidArgument for bad options.
Result<WordMapEvaluation> evaluate_word_map(const std::vector<WordTrial>& train,
                                            const std::vector<WordTrial>& test,
                                            const std::set<std::string>& keywords,
                                            const WordMapLearnOptions& options = {},
                                            const WordMap* generic = nullptr);

// A learned map behind the two calls the speech eval's WordMapper takes (train on (prompt, heard)
// pairs, then apply to heard words), so server/ can plug fusion into `hri eval speech`:
//   LearnedWordMapper m(keywords);
//   WordMapper wm{[&](const auto& pairs) { m.train(pairs); },
//                 [&](const auto& heard) { return m.apply(heard); }};
// train() replaces the map (a failure leaves it empty and is kept in status()). apply() gives the
// interpreted texts (learned map, then `generic` when given). Thread: one thread at a time.
class LearnedWordMapper {
 public:
  explicit LearnedWordMapper(std::set<std::string> keywords, WordMapLearnOptions options = {},
                             const WordMap* generic = nullptr);
  void train(
      const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>>& pairs);
  std::vector<std::string> apply(const std::vector<std::string>& heard) const;
  const WordMap& map() const { return map_; }
  const Status& status() const { return status_; }
  const WordMapLearning& learning() const { return learning_; }

 private:
  std::set<std::string> keywords_;
  WordMapLearnOptions options_;
  const WordMap* generic_;  // not owned; may be null
  WordMap map_;
  WordMapLearning learning_;
  Status status_;
};

}  // namespace hri
