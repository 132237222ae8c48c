// The words the speech recogniser's domain mode understands (thesis 6.2.1: the interaction
// scenario decides what people say to the robot), by class. The bundled default is
// perception/models/speech_vocabulary.json (format in perception/models/README.md); server/
// merges the world model's object types and colours, the places, the known people and the heard
// side of the word maps into it and hands the result to Recognizer::set_vocabulary().
//
// Entries are lower case; an entry may be a phrase ("pick up", "go to"): the grammar is built of
// its words. `id()` is a short hash of the sorted content, recorded in each utterance
// (SpeechUtterance::vocabulary) so a log says which vocabulary a word was decoded with.
//
// Command grammar (thesis 6.2.4.1, Table 6-1): `grammar` holds the command TEMPLATES as data
// ("bring [me] <object> [<location>]") whose slots are the classes above (<objects>, <places>,
// ...) or named rules built of them (<object> = "[<determiner>] [<colours>] <objects> ..."), so
// adding an object type or a place extends every template. grammar_jsgf() turns it into the
// domain search's JSGF: the templates and verb-less fragments ("the red cup", "left"), wrapped
// in politeness words, and optionally the free loop over every word as a second alternative (so
// a sentence outside the templates still gives its words; off by default, see `loop`). Template
// syntax (a JSGF subset): lower-case words, <name> (a class or a rule), [optional], (grouping),
// a | b, and * or + after a <name> or a ( ) group.
// Plain value type; no shared state, any thread.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "storage/events/status.h"

namespace hri::speech {

struct CommandGrammar {
  // The whole utterance over the rules <command> (= any of `commands`) and <fragment> (= any of
  // `fragments`), e.g. "[<polite>] (<command> | <fragment>) [<thanks>]".
  std::string sentence;
  std::vector<std::pair<std::string, std::string>> rules;  // name → template, in file order
  std::vector<std::string> commands;                       // templates with a verb
  std::vector<std::string> fragments;                      // templates without one
  // The free word loop as a second alternative of the utterance. Off in the bundled file: it
  // costs sentences dearly and sphinxbase 5prealpha's FSG ignores JSGF weights (/0.05/ and
  // /1e-12/ decode the same), so it cannot be made a low-weight fallback (README "Speech").
  bool loop = false;
  // pocketsphinx options of the domain search alone ({"-wip", "0.01"}); floating-point
  // options only: -wip -pip -lw -fillprob -silprob -beam -wbeam -pbeam.
  std::vector<std::pair<std::string, std::string>> decoder;
  bool empty() const { return commands.empty() && fragments.empty(); }
};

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
  // First names the answer to "What is your name?" is heard among (the recogniser's `name`
  // search, RecognitionMode::kName). Not part of the domain grammar, words() or keywords(): a
  // stranger's name is no command word.
  std::vector<std::string> names;
  std::vector<std::string> function_words;  // "me", "the", "please": decoded, never keywords
  std::vector<std::string> extra;  // heard sides of word maps ("cop"), so they can be heard
  CommandGrammar grammar;          // empty: the domain search is the free word loop alone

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
  // Adds every entry of `other` to the same class here; takes other's grammar when this has
  // none.
  void merge(const Vocabulary& other);

  // The JSGF of the domain search (grammar "hri", public rule <utterance>). Without templates:
  // the free loop over words() alone. Words for which `known` is false (not in the decoder's
  // dictionary) are left out; an alternative that needs a left-out word or an empty class is
  // dropped, an optional part that does is dropped. InvalidArgument for a template that does
  // not parse or names an unknown rule, or when no word is left.
  Result<std::string> grammar_jsgf(
      const std::function<bool(const std::string&)>& known = nullptr) const;

  // Every distinct word of every entry (phrases split) and of the grammar's templates, sorted;
  // `names` left out (name_entries()).
  std::vector<std::string> words() const;
  // The entries of `names` and `people` together (a known person may be enrolled again under
  // the same name only to be told so), sorted, distinct.
  std::vector<std::string> name_entries() const;
  // The words that carry meaning for fusion (every class but function_words and extra): the
  // keywords of the sentence evaluation.
  std::vector<std::string> keywords() const;
  // 12 hex digits: FNV-1a 64 of "class:entry\n" lines (and "grammar:…" lines), sorted. Equal
  // content → equal id.
  std::string id() const;
};

}  // namespace hri::speech
