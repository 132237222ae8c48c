#include "perception/speech/vocabulary.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace hri {
struct EmbeddedFile {
  const char* name;
  const char* text;
};
extern const EmbeddedFile kEmbeddedModels[];
}  // namespace hri

namespace hri::speech {
namespace {

constexpr const char* kBuiltinName = "speech_vocabulary.json";
constexpr const char* kFormat = "hri-speech-vocabulary/1";

// Lower case, runs of spaces collapsed, trimmed; empty when a character is not a letter, an
// apostrophe or a space.
std::string normalise_entry(std::string_view entry) {
  std::string out;
  bool space = false;
  for (char c : entry) {
    if (c == ' ' || c == '\t') {
      space = !out.empty();
      continue;
    }
    const bool letter = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '\'';
    if (!letter) return {};
    if (space) out += ' ';
    space = false;
    out += static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
  }
  return out;
}

void split_words(const std::string& entry, std::set<std::string>* out) {
  std::istringstream in(entry);
  std::string w;
  while (in >> w) out->insert(w);
}

}  // namespace

const std::vector<std::string>& Vocabulary::class_names() {
  static const std::vector<std::string> names = {
      "actions", "objects", "colours", "places",         "directions", "demonstratives",
      "yes_no",  "digits",  "people",  "function_words", "extra"};
  return names;
}

std::vector<std::string>* Vocabulary::find_class(std::string_view name) {
  return const_cast<std::vector<std::string>*>(std::as_const(*this).find_class(name));
}

const std::vector<std::string>* Vocabulary::find_class(std::string_view name) const {
  const std::vector<std::string>* members[] = {&actions,    &objects,        &colours, &places,
                                               &directions, &demonstratives, &yes_no,  &digits,
                                               &people,     &function_words, &extra};
  const auto& names = class_names();
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return members[i];
  return nullptr;
}

Status Vocabulary::add(std::string_view cls, std::string_view entry) {
  auto* members = find_class(cls);
  if (!members)
    return Status::InvalidArgument("unknown vocabulary class '" + std::string(cls) + "'");
  const std::string e = normalise_entry(entry);
  if (e.empty())
    return Status::InvalidArgument("vocabulary entry '" + std::string(entry) + "' in " +
                                   std::string(cls) +
                                   " is not a word or phrase of letters and apostrophes");
  if (std::find(members->begin(), members->end(), e) == members->end()) members->push_back(e);
  return Status::Ok();
}

void Vocabulary::merge(const Vocabulary& other) {
  for (const auto& cls : class_names())
    for (const auto& e : *other.find_class(cls)) (void)add(cls, e);  // entries already valid
}

std::vector<std::string> Vocabulary::words() const {
  std::set<std::string> all;
  for (const auto& cls : class_names())
    for (const auto& e : *find_class(cls)) split_words(e, &all);
  return {all.begin(), all.end()};
}

std::vector<std::string> Vocabulary::keywords() const {
  std::set<std::string> all;
  for (const auto& cls : class_names()) {
    if (cls == "function_words" || cls == "extra") continue;
    for (const auto& e : *find_class(cls)) split_words(e, &all);
  }
  return {all.begin(), all.end()};
}

std::string Vocabulary::id() const {
  std::vector<std::string> lines;
  for (const auto& cls : class_names())
    for (const auto& e : *find_class(cls)) lines.push_back(cls + ":" + e + "\n");
  std::sort(lines.begin(), lines.end());
  lines.erase(std::unique(lines.begin(), lines.end()), lines.end());
  std::uint64_t h = 1469598103934665603ull;
  for (const auto& l : lines)
    for (unsigned char c : l) {
      h ^= c;
      h *= 1099511628211ull;
    }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return std::string(buf, 12);
}

Result<Vocabulary> Vocabulary::from_json(std::string_view text, const std::string& origin) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(origin + ": not JSON: " + e.what());
  }
  if (!j.is_object()) return Status::InvalidArgument(origin + ": not a JSON object");
  if (j.value("format", std::string()) != kFormat)
    return Status::InvalidArgument(origin + ": format is not " + kFormat);
  Vocabulary v;
  for (const auto& [key, value] : j.items()) {
    if (key == "format") continue;
    if (!v.find_class(key))
      return Status::InvalidArgument(origin + ": unknown vocabulary class '" + key + "'");
    if (!value.is_array())
      return Status::InvalidArgument(origin + ": '" + key + "' is not an array");
    for (const auto& e : value) {
      if (!e.is_string())
        return Status::InvalidArgument(origin + ": an entry of '" + key + "' is not a string");
      Status s = v.add(key, e.get<std::string>());
      if (!s.ok()) return Status::InvalidArgument(origin + ": " + s.message());
    }
  }
  return v;
}

std::string Vocabulary::to_json() const {
  nlohmann::ordered_json j;
  j["format"] = kFormat;
  for (const auto& cls : class_names()) j[cls] = *find_class(cls);
  return j.dump(2);
}

Result<Vocabulary> Vocabulary::builtin() {
  for (const EmbeddedFile* f = kEmbeddedModels; f->name; ++f)
    if (std::string_view(f->name) == kBuiltinName)
      return from_json(f->text, std::string("builtin ") + kBuiltinName);
  return Status::NotFound(std::string("no builtin ") + kBuiltinName +
                          " in this build (perception/models/)");
}

}  // namespace hri::speech
