#include "perception/speech/vocabulary.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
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

// ---- command templates -----------------------------------------------------------------------

const std::set<std::string> kDecoderOptions = {"-wip",     "-pip",  "-lw",    "-fillprob",
                                               "-silprob", "-beam", "-wbeam", "-pbeam"};

struct Token {
  enum Kind { kWord, kRef, kOpen, kClose, kOptOpen, kOptClose, kBar, kRepeat } kind;
  std::string text;
};

// Splits a template into tokens; InvalidArgument naming the template for any other character.
Result<std::vector<Token>> tokenize(const std::string& t) {
  std::vector<Token> out;
  for (size_t i = 0; i < t.size();) {
    const char c = t[i];
    if (c == ' ' || c == '\t') {
      ++i;
    } else if (c == '(' || c == ')' || c == '[' || c == ']' || c == '|') {
      out.push_back({c == '('   ? Token::kOpen
                     : c == ')' ? Token::kClose
                     : c == '[' ? Token::kOptOpen
                     : c == ']' ? Token::kOptClose
                                : Token::kBar,
                     std::string(1, c)});
      ++i;
    } else if (c == '*' || c == '+') {
      out.push_back({Token::kRepeat, std::string(1, c)});
      ++i;
    } else if (c == '<') {
      const auto close = t.find('>', i);
      if (close == std::string::npos)
        return Status::InvalidArgument("template '" + t + "': '<' without '>'");
      std::string name = t.substr(i + 1, close - i - 1);
      for (char n : name)
        if (!((n >= 'a' && n <= 'z') || n == '_'))
          return Status::InvalidArgument("template '" + t + "': bad rule name <" + name + ">");
      out.push_back({Token::kRef, name});
      i = close + 1;
    } else if ((c >= 'a' && c <= 'z') || c == '\'') {
      size_t j = i;
      while (j < t.size() && ((t[j] >= 'a' && t[j] <= 'z') || t[j] == '\'')) ++j;
      out.push_back({Token::kWord, t.substr(i, j - i)});
      i = j;
    } else {
      return Status::InvalidArgument("template '" + t + "': unexpected character '" +
                                     std::string(1, c) +
                                     "' (lower-case words, <rule>, [ ], ( ), |, * +)");
    }
  }
  return out;
}

struct Node;
using Seq = std::vector<Node>;
struct Alt {
  std::vector<Seq> seqs;
};
struct Node {
  enum Kind { kWord, kRef, kGroup, kOptional } kind;
  std::string text;  // word or rule name
  Alt alt;           // group and optional
  char repeat = 0;   // '*' or '+' after a <rule> or a ( ) group, else 0
};

class TemplateParser {
 public:
  TemplateParser(const std::string& text, std::vector<Token> tokens)
      : text_(text), tokens_(std::move(tokens)) {}
  Result<Alt> parse() {
    Alt a;
    if (Status s = alt(&a); !s.ok()) return s;
    if (pos_ != tokens_.size()) return error("unbalanced '" + tokens_[pos_].text + "'");
    return a;
  }

 private:
  Status error(const std::string& what) const {
    return Status::InvalidArgument("template '" + text_ + "': " + what);
  }
  Status alt(Alt* out) {
    for (;;) {
      Seq seq;
      while (pos_ < tokens_.size()) {
        const Token& t = tokens_[pos_];
        if (t.kind == Token::kWord || t.kind == Token::kRef) {
          seq.push_back({t.kind == Token::kWord ? Node::kWord : Node::kRef, t.text, {}});
          ++pos_;
        } else if (t.kind == Token::kOpen || t.kind == Token::kOptOpen) {
          const bool optional = t.kind == Token::kOptOpen;
          ++pos_;
          Node n{optional ? Node::kOptional : Node::kGroup, "", {}};
          if (Status s = alt(&n.alt); !s.ok()) return s;
          const auto want = optional ? Token::kOptClose : Token::kClose;
          if (pos_ >= tokens_.size() || tokens_[pos_].kind != want)
            return error(std::string("missing '") + (optional ? "]" : ")") + "'");
          ++pos_;
          seq.push_back(std::move(n));
        } else if (t.kind == Token::kRepeat) {
          if (seq.empty() || seq.back().repeat || seq.back().kind == Node::kWord ||
              seq.back().kind == Node::kOptional)
            return error("'" + t.text + "' must follow a <rule> or a ( ) group");
          seq.back().repeat = t.text[0];
          ++pos_;
        } else {
          break;
        }
      }
      if (seq.empty()) return error("an empty alternative");
      out->seqs.push_back(std::move(seq));
      if (pos_ < tokens_.size() && tokens_[pos_].kind == Token::kBar) {
        ++pos_;
        continue;
      }
      return Status::Ok();
    }
  }
  std::string text_;
  std::vector<Token> tokens_;
  size_t pos_ = 0;
};

Result<Alt> parse_template(const std::string& text) {
  auto tokens = tokenize(text);
  if (!tokens.ok()) return tokens.status();
  return TemplateParser(text, std::move(*tokens)).parse();
}

// Every template of a grammar, as (what, text), <command> and <fragment> being rules.
std::vector<std::pair<std::string, std::string>> grammar_rules(const CommandGrammar& g) {
  std::vector<std::pair<std::string, std::string>> rules = g.rules;
  auto join = [](const std::vector<std::string>& ts) {
    std::string out;
    for (const auto& t : ts) out += (out.empty() ? "(" : " | (") + t + ")";
    return out;
  };
  if (!g.commands.empty()) rules.emplace_back("command", join(g.commands));
  if (!g.fragments.empty()) rules.emplace_back("fragment", join(g.fragments));
  return rules;
}

// Emits JSGF rule bodies, leaving out unknown words and whatever needs them.
class JsgfEmitter {
 public:
  JsgfEmitter(const Vocabulary& v, const std::function<bool(const std::string&)>& known)
      : v_(v), known_(known) {
    for (auto& [name, text] : grammar_rules(v.grammar)) templates_[name] = text;
  }

  // "<r_name>" or "<c_name>" when the rule or class can match something; nullopt when empty.
  Result<std::optional<std::string>> ref(const std::string& name) {
    if (const auto* cls = v_.find_class(name)) {
      auto [it, fresh] = bodies_.try_emplace("c_" + name);
      if (fresh) {
        std::string body;
        for (const auto& e : *cls)
          if (all_known(e)) body += (body.empty() ? "" : " | ") + e;
        it->second = body;
        if (!body.empty()) order_.push_back("c_" + name);
      }
      if (it->second.empty()) return std::optional<std::string>();
      return std::optional<std::string>("<c_" + name + ">");
    }
    // An empty template list is an empty rule (a sentence over <command> with no commands).
    if ((name == "command" && v_.grammar.commands.empty()) ||
        (name == "fragment" && v_.grammar.fragments.empty()))
      return std::optional<std::string>();
    auto t = templates_.find(name);
    if (t == templates_.end())
      return Status::InvalidArgument("grammar: unknown rule or class <" + name + ">");
    const std::string key = "r_" + name;
    if (auto b = bodies_.find(key); b != bodies_.end()) {
      if (b->second == kInProgress)
        return Status::InvalidArgument("grammar: rule <" + name + "> refers to itself");
      if (b->second.empty()) return std::optional<std::string>();
      return std::optional<std::string>("<" + key + ">");
    }
    bodies_[key] = kInProgress;
    auto parsed = parse_template(t->second);
    if (!parsed.ok()) return parsed.status();
    auto body = alt(*parsed);
    if (!body.ok()) return body.status();
    bodies_[key] = body->value_or("");
    if (!body->has_value()) return std::optional<std::string>();
    order_.push_back(key);
    return std::optional<std::string>("<" + key + ">");
  }

  Result<std::optional<std::string>> alt(const Alt& a) {
    std::string out;
    for (const auto& seq : a.seqs) {
      auto s = this->seq(seq);
      if (!s.ok()) return s.status();
      if (s->has_value()) out += (out.empty() ? "" : " | ") + **s;
    }
    if (out.empty()) return std::optional<std::string>();
    return std::optional<std::string>(out);
  }

  std::string rules_text() const {
    std::string out;
    for (const auto& k : order_) out += "<" + k + "> = " + bodies_.at(k) + ";\n";
    return out;
  }

 private:
  static constexpr const char* kInProgress = "\x01";

  bool all_known(const std::string& entry) const {
    if (!known_) return true;
    std::istringstream in(entry);
    std::string w;
    while (in >> w)
      if (!known_(w)) return false;
    return true;
  }

  Result<std::optional<std::string>> seq(const Seq& s) {
    std::string out;
    bool required = false;
    for (const auto& n : s) {
      std::optional<std::string> part;
      if (n.kind == Node::kWord) {
        if (!all_known(n.text)) return std::optional<std::string>();
        part = n.text;
        required = true;
      } else if (n.kind == Node::kRef) {
        auto r = ref(n.text);
        if (!r.ok()) return r.status();
        if (!r->has_value()) {
          if (n.repeat == '*') continue;
          return std::optional<std::string>();
        }
        part = **r + (n.repeat ? std::string(1, n.repeat) : "");
        required = required || n.repeat != '*';
      } else {
        auto inner = alt(n.alt);
        if (!inner.ok()) return inner.status();
        if (!inner->has_value()) {
          if (n.kind == Node::kGroup && n.repeat != '*') return std::optional<std::string>();
          continue;  // an optional part that cannot match anything
        }
        const bool opt = n.kind == Node::kOptional;
        part = (opt ? "[" : "(") + **inner + (opt ? "]" : ")") +
               (n.repeat ? std::string(1, n.repeat) : "");
        required = required || (!opt && n.repeat != '*');
      }
      out += (out.empty() ? "" : " ") + *part;
    }
    // All parts optional: it could match nothing, which the utterance must not.
    if (!required) return std::optional<std::string>();
    return std::optional<std::string>(out);
  }

  const Vocabulary& v_;
  const std::function<bool(const std::string&)>& known_;
  std::map<std::string, std::string> templates_;
  std::map<std::string, std::string> bodies_;  // "c_objects" / "r_object" → body ("" = empty)
  std::vector<std::string> order_;             // emitted rules, first needed first
};

}  // namespace

const std::vector<std::string>& Vocabulary::class_names() {
  static const std::vector<std::string> classes = {
      "actions", "objects", "colours", "places", "directions",     "demonstratives",
      "yes_no",  "digits",  "people",  "names",  "function_words", "extra"};
  return classes;
}

std::vector<std::string>* Vocabulary::find_class(std::string_view name) {
  return const_cast<std::vector<std::string>*>(std::as_const(*this).find_class(name));
}

const std::vector<std::string>* Vocabulary::find_class(std::string_view name) const {
  const std::vector<std::string>* members[] = {
      &actions, &objects, &colours, &places, &directions,     &demonstratives,
      &yes_no,  &digits,  &people,  &names,  &function_words, &extra};
  const auto& classes = class_names();
  for (size_t i = 0; i < classes.size(); ++i)
    if (classes[i] == name) return members[i];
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
  if (grammar.empty() && grammar.rules.empty()) grammar = other.grammar;
}

std::vector<std::string> Vocabulary::words() const {
  std::set<std::string> all;
  for (const auto& cls : class_names())
    if (cls != "names")
      for (const auto& e : *find_class(cls)) split_words(e, &all);
  std::vector<std::string> templates = {grammar.sentence};
  for (const auto& [name, text] : grammar_rules(grammar)) templates.push_back(text);
  for (const auto& t : templates) {
    auto tokens = tokenize(t);
    if (!tokens.ok()) continue;  // grammar_jsgf() reports it
    for (const auto& tok : *tokens)
      if (tok.kind == Token::kWord) all.insert(tok.text);
  }
  return {all.begin(), all.end()};
}

Result<std::string> Vocabulary::grammar_jsgf(
    const std::function<bool(const std::string&)>& known) const {
  std::string loop;
  for (const auto& w : words())
    if (!known || known(w)) loop += (loop.empty() ? "" : " | ") + w;
  if (loop.empty()) return Status::InvalidArgument("grammar: no word of the vocabulary is known");
  const std::string head = "#JSGF V1.0;\ngrammar hri;\n";
  if (grammar.empty()) return head + "public <utterance> = <word>+;\n<word> = " + loop + ";\n";
  JsgfEmitter emitter(*this, known);
  const std::string sentence =
      grammar.sentence.empty() ? std::string(grammar.commands.empty()    ? "<fragment>"
                                             : grammar.fragments.empty() ? "<command>"
                                                                         : "<command> | <fragment>")
                               : grammar.sentence;
  auto parsed = parse_template(sentence);
  if (!parsed.ok()) return parsed.status();
  auto body = emitter.alt(*parsed);
  if (!body.ok()) return body.status();
  // Every rule is checked, also those the sentence does not use.
  for (const auto& [name, text] : grammar_rules(grammar))
    if (auto r = emitter.ref(name); !r.ok()) return r.status();
  std::string out = head;
  if (!body->has_value()) {
    out += "public <utterance> = <loop>;\n";
  } else if (!grammar.loop) {
    out += "public <utterance> = <sentence>;\n";
  } else {
    out += "public <utterance> = <sentence> | <loop>;\n";
  }
  if (body->has_value()) out += "<sentence> = " + **body + ";\n";
  if (!body->has_value() || grammar.loop) out += "<loop> = <word>+;\n<word> = " + loop + ";\n";
  out += emitter.rules_text();
  return out;
}

std::vector<std::string> Vocabulary::keywords() const {
  std::set<std::string> all;
  for (const auto& cls : class_names()) {
    if (cls == "function_words" || cls == "extra" || cls == "names") continue;
    for (const auto& e : *find_class(cls)) split_words(e, &all);
  }
  return {all.begin(), all.end()};
}

std::vector<std::string> Vocabulary::name_entries() const {
  std::set<std::string> all(names.begin(), names.end());
  all.insert(people.begin(), people.end());
  return {all.begin(), all.end()};
}

std::string Vocabulary::id() const {
  std::vector<std::string> lines;
  for (const auto& cls : class_names())
    for (const auto& e : *find_class(cls)) lines.push_back(cls + ":" + e + "\n");
  if (!grammar.empty() || !grammar.rules.empty()) {
    lines.push_back("grammar:sentence:" + grammar.sentence + "\n");
    for (const auto& [name, text] : grammar_rules(grammar))
      lines.push_back("grammar:rule:" + name + "=" + text + "\n");
    lines.push_back(std::string("grammar:loop:") + (grammar.loop ? "yes" : "no") + "\n");
    for (const auto& [k, v] : grammar.decoder)
      lines.push_back("grammar:decoder:" + k + "=" + v + "\n");
  }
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

namespace {

Status parse_grammar(const nlohmann::json& j, const std::string& origin, CommandGrammar* g) {
  auto bad = [&origin](const std::string& what) {
    return Status::InvalidArgument(origin + ": grammar: " + what);
  };
  if (!j.is_object()) return bad("not an object");
  for (const auto& [key, value] : j.items()) {
    if (key == "sentence") {
      if (!value.is_string()) return bad("'sentence' is not a string");
      g->sentence = value.get<std::string>();
    } else if (key == "rules") {
      if (!value.is_object()) return bad("'rules' is not an object");
      for (const auto& [name, text] : value.items()) {
        if (!text.is_string()) return bad("rule '" + name + "' is not a string");
        if (Vocabulary().find_class(name) || name == "command" || name == "fragment")
          return bad("rule '" + name + "' has the name of a class or of a template list");
        g->rules.emplace_back(name, text.get<std::string>());
      }
    } else if (key == "commands" || key == "fragments") {
      if (!value.is_array()) return bad("'" + key + "' is not an array");
      for (const auto& t : value) {
        if (!t.is_string()) return bad("an entry of '" + key + "' is not a string");
        (key == "commands" ? g->commands : g->fragments).push_back(t.get<std::string>());
      }
    } else if (key == "loop") {
      if (!value.is_boolean()) return bad("'loop' is not true or false");
      g->loop = value.get<bool>();
    } else if (key == "decoder") {
      if (!value.is_object()) return bad("'decoder' is not an object");
      for (const auto& [opt, v] : value.items()) {
        if (!kDecoderOptions.count(opt))
          return bad("decoder option '" + opt + "' is not one of -wip -pip -lw -fillprob " +
                     "-silprob -beam -wbeam -pbeam");
        std::string text = v.is_string() ? v.get<std::string>() : v.is_number() ? v.dump() : "";
        char* end = nullptr;
        if (text.empty() || (std::strtod(text.c_str(), &end), *end != '\0'))
          return bad("decoder option '" + opt + "' is not a number");
        g->decoder.emplace_back(opt, text);
      }
    } else {
      return bad("unknown key '" + key + "'");
    }
  }
  return Status::Ok();
}

}  // namespace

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
    if (key == "grammar") {
      if (Status s = parse_grammar(value, origin, &v.grammar); !s.ok()) return s;
      continue;
    }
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
  if (auto g = v.grammar_jsgf(); !g.ok())
    return Status::InvalidArgument(origin + ": " + g.status().message());
  return v;
}

std::string Vocabulary::to_json() const {
  nlohmann::ordered_json j;
  j["format"] = kFormat;
  for (const auto& cls : class_names()) j[cls] = *find_class(cls);
  if (!grammar.empty() || !grammar.rules.empty()) {
    nlohmann::ordered_json g;
    g["sentence"] = grammar.sentence;
    g["rules"] = nlohmann::ordered_json::object();
    for (const auto& [name, text] : grammar.rules) g["rules"][name] = text;
    g["commands"] = grammar.commands;
    g["fragments"] = grammar.fragments;
    g["loop"] = grammar.loop;
    g["decoder"] = nlohmann::ordered_json::object();
    for (const auto& [k, v] : grammar.decoder) g["decoder"][k] = v;
    j["grammar"] = g;
  }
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
