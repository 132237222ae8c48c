// The words the speech recogniser's domain mode understands (thesis 6.2.1: the interaction
// scenario decides what people say to the robot), by class. The bundled default is
// perception/models/speech_vocabulary.json (format in perception/models/README.md); server/
// merges the world model's object types and colours, the places, the known people and the heard
// side of the word maps into it and hands the result to Recognizer::set_vocabulary().
//
// Entries are lower case; an entry may be a phrase ("pick up", "go to"): the grammar is built of
// its words. `id()` is a short hash of the sorted content, recorded in each utterance
// (SpeechUtterance::vocabulary) so a log says which vocabulary a word was decoded with.
// Plain value type; no shared state, any thread.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "storage/events/status.h"

namespace hri::speech {

struct Vocabulary {
  std::vector<std::string> actions;         // verbs and phrases of Table 6-1 ("pick up", "stop")
  std::vector<std::string> objects;         // object types ("cup", "box")
  std::vector<std::string> colours;         // "red", "blue"
  std::vector<std::string> places;          // "kitchen", "table"
  std::vector<std::string> directions;      // "left", "forward", "up"
  std::vector<std::string> demonstratives;  // "this", "that", "here", "there"
  std::vector<std::string> yes_no;          // "yes", "no"
  std::vector<std::string> digits;          // "zero".."ten" (ids: "cup number one")
  std::vector<std::string> people;          // names of known people
  std::vector<std::string> function_words;  // "me", "the", "please": decoded, never keywords
  std::vector<std::string> extra;  // heard sides of word maps ("cop"), so they can be heard

  // The class names, in the order of the members above (the JSON keys).
  static const std::vector<std::string>& class_names();
  // The member of that class; nullptr for an unknown name.
  std::vector<std::string>* find_class(std::string_view name);
  const std::vector<std::string>* find_class(std::string_view name) const;

  // The bundled default (perception/models/speech_vocabulary.json, compiled in).
  static Result<Vocabulary> builtin();
  // Parses the format of speech_vocabulary.json; `origin` names the text in errors.
  // InvalidArgument for bad JSON, an unknown class, or an entry that is not a lower-case word
  // or phrase of letters and apostrophes.
  static Result<Vocabulary> from_json(std::string_view text, const std::string& origin);
  std::string to_json() const;

  // Adds `entry` (normalised to lower case, spaces collapsed) to class `cls` unless present.
  // InvalidArgument for an unknown class or an entry with other characters than letters,
  // apostrophes and spaces.
  Status add(std::string_view cls, std::string_view entry);
  // Adds every entry of `other` to the same class here.
  void merge(const Vocabulary& other);

  // Every distinct word of every entry (phrases split), sorted.
  std::vector<std::string> words() const;
  // The words that carry meaning for fusion (every class but function_words and extra): the
  // keywords of the sentence evaluation.
  std::vector<std::string> keywords() const;
  // 12 hex digits: FNV-1a 64 of "class:entry\n" lines, sorted. Equal content → equal id.
  std::string id() const;
};

}  // namespace hri::speech
