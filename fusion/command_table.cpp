#include "fusion/command_table.h"

#include <nlohmann/json.hpp>
#include <stdexcept>

#include "fusion/word_map.h"  // split_words, normalize_word
#include "storage/events/embedded_file.h"

namespace hri {

extern const EmbeddedFile kEmbeddedFusionModels[];

namespace {

constexpr char kFormat[] = "hri-command-table/1";
constexpr char kBuiltinFile[] = "command_table.json";

using nlohmann::json;

// Parsing state: the file name and JSON pointers for errors.
struct Parser {
  std::string name;
  Status error(const std::string& where, const std::string& what) const {
    return Status::InvalidArgument(where + ": " + what + " (in " + name + ")", where);
  }
  Result<std::vector<std::string>> words(const json& j, const std::string& where) const {
    if (!j.is_array()) return error(where, "must be an array of words");
    std::vector<std::string> out;
    for (size_t i = 0; i < j.size(); ++i) {
      if (!j[i].is_string() || j[i].get<std::string>().empty())
        return error(where + "/" + std::to_string(i), "must be a non-empty string");
      out.push_back(normalize_word(j[i].get<std::string>()));
    }
    return out;
  }
  Status weight(const json& obj, const char* key, const std::string& where, double* out) const {
    if (!obj.contains(key)) return Status::Ok();
    const json& v = obj.at(key);
    if (!v.is_number() || v.get<double>() < 0 || v.get<double>() > 1)
      return error(where + "/" + key, "must be a number in [0, 1]");
    *out = v.get<double>();
    return Status::Ok();
  }
};

bool known_key(const json& obj, std::initializer_list<const char*> keys, std::string* bad) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool ok = false;
    for (const char* k : keys) ok = ok || it.key() == k;
    if (!ok) {
      *bad = it.key();
      return false;
    }
  }
  return true;
}

}  // namespace

std::string_view to_string(CommandClass c) {
  switch (c) {
    case CommandClass::kObject:
      return "object";
    case CommandClass::kPlace:
      return "place";
    case CommandClass::kDirection:
      return "direction";
  }
  return "object";
}

std::optional<CommandClass> parse_command_class(std::string_view s) {
  if (s == "object") return CommandClass::kObject;
  if (s == "place") return CommandClass::kPlace;
  if (s == "direction") return CommandClass::kDirection;
  return std::nullopt;
}

bool ActionDef::needs_class(CommandClass c) const {
  for (CommandClass n : needs)
    if (n == c) return true;
  return false;
}

Result<CommandTable> CommandTable::parse(std::string_view text, std::string_view name) {
  Parser p{std::string(name)};
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    return Status::InvalidArgument("malformed JSON at byte " + std::to_string(e.byte) + " (in " +
                                   std::string(name) + ")");
  }
  if (!doc.is_object()) return p.error("", "the table must be a JSON object");
  std::string bad;
  if (!known_key(
          doc,
          {"format", "description", "weights", "speech_weights", "tie_margin", "confirm", "actions",
           "directions", "deictic_words", "region_words", "answers", "gestures", "infer_prefer"},
          &bad))
    return p.error("/" + bad, "unknown field");
  if (doc.value("format", "") != kFormat)
    return p.error("/format", std::string("must be \"") + kFormat + "\"");

  CommandTable t;
  if (doc.contains("weights")) {
    const json& w = doc.at("weights");
    if (!w.is_object()) return p.error("/weights", "must be an object");
    if (!known_key(w, {"speech", "pointing", "gaze", "posture", "motion"}, &bad))
      return p.error("/weights/" + bad, "unknown mode (speech, pointing, gaze, posture, motion)");
    for (auto [k, out] :
         {std::pair{"speech", &t.weights_.speech}, std::pair{"pointing", &t.weights_.pointing},
          std::pair{"gaze", &t.weights_.gaze}, std::pair{"posture", &t.weights_.posture},
          std::pair{"motion", &t.weights_.motion}})
      if (Status s = p.weight(w, k, "/weights", out); !s.ok()) return s;
  }
  if (doc.contains("speech_weights")) {
    const json& w = doc.at("speech_weights");
    if (!w.is_object()) return p.error("/speech_weights", "must be an object");
    if (!known_key(w, {"colour", "type", "region", "side"}, &bad))
      return p.error("/speech_weights/" + bad, "unknown attribute (colour, type, region, side)");
    for (auto [k, out] : {std::pair{"colour", &t.speech_weights_.colour},
                          std::pair{"type", &t.speech_weights_.type},
                          std::pair{"region", &t.speech_weights_.region},
                          std::pair{"side", &t.speech_weights_.side}})
      if (Status s = p.weight(w, k, "/speech_weights", out); !s.ok()) return s;
  }
  if (Status s = p.weight(doc, "tie_margin", "", &t.tie_margin_); !s.ok()) return s;
  if (doc.contains("confirm")) {
    const std::string c = doc.at("confirm").is_string() ? doc.at("confirm").get<std::string>() : "";
    if (c == "always")
      t.confirm_ = ConfirmPolicy::kAlways;
    else if (c == "risky")
      t.confirm_ = ConfirmPolicy::kRisky;
    else if (c == "never")
      t.confirm_ = ConfirmPolicy::kNever;
    else
      return p.error("/confirm", "must be \"always\", \"risky\" or \"never\"");
  }

  if (!doc.contains("actions") || !doc.at("actions").is_array() || doc.at("actions").empty())
    return p.error("/actions", "must be a non-empty array");
  const json& actions = doc.at("actions");
  for (size_t i = 0; i < actions.size(); ++i) {
    const std::string at = "/actions/" + std::to_string(i);
    const json& a = actions[i];
    if (!a.is_object()) return p.error(at, "must be an object");
    if (!known_key(a, {"name", "words", "needs", "risky", "when_holding", "stop", "steps", "text"},
                   &bad))
      return p.error(at + "/" + bad, "unknown field");
    ActionDef d;
    if (!a.contains("name") || !a.at("name").is_string() || a.at("name").get<std::string>().empty())
      return p.error(at + "/name", "must be a non-empty string");
    d.name = a.at("name").get<std::string>();
    if (t.action(d.name)) return p.error(at + "/name", "action '" + d.name + "' defined twice");
    if (!a.contains("words")) return p.error(at + "/words", "is required");
    auto phrases = p.words(a.at("words"), at + "/words");
    if (!phrases.ok()) return phrases.status();
    for (const std::string& ph : *phrases) {
      auto w = split_words(ph);
      if (!w.empty()) d.phrases.push_back(std::move(w));
    }
    if (a.contains("needs")) {
      const json& n = a.at("needs");
      if (!n.is_array()) return p.error(at + "/needs", "must be an array of classes");
      for (size_t k = 0; k < n.size(); ++k) {
        auto c = n[k].is_string() ? parse_command_class(n[k].get<std::string>()) : std::nullopt;
        if (!c)
          return p.error(at + "/needs/" + std::to_string(k),
                         "unknown class " + n[k].dump() + " (object, place, direction)");
        d.needs.push_back(*c);
      }
    }
    for (auto [k, out] : {std::pair{"risky", &d.risky}, std::pair{"when_holding", &d.when_holding},
                          std::pair{"stop", &d.stop}}) {
      if (!a.contains(k)) continue;
      if (!a.at(k).is_boolean()) return p.error(at + "/" + k, "must be true or false");
      *out = a.at(k).get<bool>();
    }
    if (a.contains("steps")) {
      const json& st = a.at("steps");
      if (!st.is_array()) return p.error(at + "/steps", "must be an array");
      for (size_t k = 0; k < st.size(); ++k) {
        const std::string sat = at + "/steps/" + std::to_string(k);
        if (!st[k].is_object() || !st[k].contains("op") || !st[k].at("op").is_string())
          return p.error(sat, "must be {\"op\": …, \"target\": …}");
        ActionStep step{st[k].at("op").get<std::string>(), st[k].value("target", "")};
        if (!step.target.empty() && step.target != "user") {
          auto c = parse_command_class(step.target);
          if (!c || !d.needs_class(*c))
            return p.error(sat + "/target",
                           "'" + step.target + "' is not a class the action needs (nor \"user\")");
        }
        d.steps.push_back(step);
      }
    }
    d.text = a.value("text", d.name);
    t.actions_.push_back(std::move(d));
  }

  if (doc.contains("infer_prefer")) {
    const json& ip = doc.at("infer_prefer");
    if (!ip.is_array()) return p.error("/infer_prefer", "must be an array of action names");
    for (size_t i = 0; i < ip.size(); ++i) {
      if (!ip[i].is_string() || !t.action(ip[i].get<std::string>()))
        return p.error("/infer_prefer/" + std::to_string(i), "unknown action " + ip[i].dump());
      t.infer_prefer_.push_back(ip[i].get<std::string>());
    }
  }
  if (doc.contains("directions")) {
    auto w = p.words(doc.at("directions"), "/directions");
    if (!w.ok()) return w.status();
    t.directions_ = *w;
  }
  if (doc.contains("deictic_words")) {
    const json& dw = doc.at("deictic_words");
    if (!dw.is_object() || !known_key(dw, {"object", "place"}, &bad))
      return p.error("/deictic_words", "must be {\"object\": [...], \"place\": [...]}");
    for (auto [k, out] :
         {std::pair{"object", &t.object_deictic_}, std::pair{"place", &t.place_deictic_}}) {
      if (!dw.contains(k)) continue;
      auto w = p.words(dw.at(k), std::string("/deictic_words/") + k);
      if (!w.ok()) return w.status();
      out->insert(w->begin(), w->end());
    }
  }
  if (doc.contains("region_words")) {
    auto w = p.words(doc.at("region_words"), "/region_words");
    if (!w.ok()) return w.status();
    t.regions_.insert(w->begin(), w->end());
  }
  if (doc.contains("answers")) {
    const json& an = doc.at("answers");
    if (!an.is_object() || !known_key(an, {"yes", "no"}, &bad))
      return p.error("/answers", "must be {\"yes\": [...], \"no\": [...]}");
    for (auto [k, out] : {std::pair{"yes", &t.yes_}, std::pair{"no", &t.no_}}) {
      if (!an.contains(k)) continue;
      auto w = p.words(an.at(k), std::string("/answers/") + k);
      if (!w.ok()) return w.status();
      out->insert(w->begin(), w->end());
    }
  }
  if (doc.contains("gestures")) {
    const json& g = doc.at("gestures");
    if (!g.is_object()) return p.error("/gestures", "must be an object");
    for (auto it = g.begin(); it != g.end(); ++it) {
      const std::string at = "/gestures/" + it.key();
      if (!it->is_object() || !known_key(*it, {"action", "direction", "answer"}, &bad))
        return p.error(at, "must be {\"action\", \"direction\", \"answer\"}");
      GestureMeaning m{it->value("action", ""), it->value("direction", ""),
                       it->value("answer", "")};
      if (!m.action.empty() && !t.action(m.action))
        return p.error(at + "/action", "unknown action '" + m.action + "'");
      if (!m.direction.empty() && !t.is_direction(m.direction))
        return p.error(at + "/direction", "unknown direction '" + m.direction + "'");
      if (!m.answer.empty() && m.answer != "yes" && m.answer != "no")
        return p.error(at + "/answer", "must be \"yes\" or \"no\"");
      t.gestures_[it.key()] = m;
    }
  }
  return t;
}

const CommandTable& CommandTable::builtin() {
  static const CommandTable kTable = [] {
    for (const EmbeddedFile* f = kEmbeddedFusionModels; f->name != nullptr; ++f) {
      if (std::string_view(f->name) != kBuiltinFile) continue;
      auto r = parse(f->text, kBuiltinFile);
      if (!r.ok()) throw std::logic_error("embedded " + r.status().to_string());
      return std::move(r).value();
    }
    throw std::logic_error(std::string("embedded fusion model ") + kBuiltinFile + " is missing");
  }();
  return kTable;
}

const ActionDef* CommandTable::action(std::string_view name) const {
  for (const auto& a : actions_)
    if (a.name == name) return &a;
  return nullptr;
}

const ActionDef* CommandTable::stop_action() const {
  for (const auto& a : actions_)
    if (a.stop) return &a;
  return nullptr;
}

bool CommandTable::is_direction(std::string_view w) const {
  for (const auto& d : directions_)
    if (d == w) return true;
  return false;
}
bool CommandTable::is_object_deictic(std::string_view w) const {
  return object_deictic_.count(w) > 0;
}
bool CommandTable::is_place_deictic(std::string_view w) const {
  return place_deictic_.count(w) > 0;
}
bool CommandTable::is_region(std::string_view w) const { return regions_.count(w) > 0; }
bool CommandTable::is_yes(std::string_view w) const { return yes_.count(w) > 0; }
bool CommandTable::is_no(std::string_view w) const { return no_.count(w) > 0; }

const GestureMeaning* CommandTable::gesture(std::string_view name) const {
  auto it = gestures_.find(name);
  return it == gestures_.end() ? nullptr : &it->second;
}

bool CommandTable::must_confirm(const ActionDef& a) const {
  if (a.stop) return false;
  switch (confirm_) {
    case ConfirmPolicy::kAlways:
      return true;
    case ConfirmPolicy::kRisky:
      return a.risky;
    case ConfirmPolicy::kNever:
      return false;
  }
  return true;
}

std::set<std::string> CommandTable::words() const {
  std::set<std::string> w;
  for (const auto& a : actions_)
    for (const auto& ph : a.phrases) w.insert(ph.begin(), ph.end());
  w.insert(directions_.begin(), directions_.end());
  for (const auto* s : {&object_deictic_, &place_deictic_, &regions_, &yes_, &no_})
    w.insert(s->begin(), s->end());
  return w;
}

}  // namespace hri
