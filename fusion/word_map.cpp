#include "fusion/word_map.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "fusion/event_user.h"
#include "storage/events/embedded_file.h"

namespace hri {

extern const EmbeddedFile kEmbeddedFusionModels[];

namespace {

constexpr char kUserErased[] = "user.erased";  // the People issue's type
constexpr char kGenericTableFile[] = "word_map_generic.json";
constexpr char kTableFormat[] = "hri-word-map/1";

// Character edit distance (for word_similarity).
int char_distance(std::string_view a, std::string_view b) {
  std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = static_cast<int>(i);
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] =
          std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

// word_similarity in thousandths, so that alignment ties compare exactly.
int similarity_milli(std::string_view a, std::string_view b) {
  return static_cast<int>(std::lround(1000.0 * word_similarity(a, b)));
}

std::vector<std::string> normalized(const std::vector<std::string>& words) {
  std::vector<std::string> out;
  out.reserve(words.size());
  for (const auto& w : words) out.push_back(normalize_word(w));
  return out;
}

std::vector<std::string> texts_of(const std::vector<SpokenWordEvent>& words) {
  std::vector<std::string> out;
  out.reserve(words.size());
  for (const auto& w : words) out.push_back(normalize_word(w.text));
  return out;
}

const WordMap& empty_map() {
  static const WordMap kEmpty;
  return kEmpty;
}

nlohmann::json entry_json(const std::string& heard, const WordMapEntry& e) {
  return {{"heard", heard}, {"intended", e.intended},         {"count", e.count},
          {"of", e.of},     {"trained_from", e.trained_from}, {"seq", e.seq},
          {"at", e.at}};
}

nlohmann::json accuracy_json(const KeywordAccuracy& a) {
  return {{"keywords", a.keywords},
          {"right_raw", a.right_raw},
          {"right_mapped", a.right_mapped},
          {"raw", a.raw()},
          {"mapped", a.mapped()}};
}

// Keyword accuracy of `trials` raw and with `map` (then `generic`).
KeywordAccuracy accuracy_on(const std::vector<WordTrial>& trials, const WordMap& map,
                            const WordMap* generic, const std::set<std::string>& keywords) {
  KeywordAccuracy acc;
  for (const auto& t : trials) {
    const auto heard = spoken_words(t.heard);
    const auto prompt = normalized(t.prompt);
    for (const auto& w : prompt) acc.keywords += keywords.count(w) ? 1 : 0;
    acc.right_raw += keywords_right(
        prompt, interpreted_texts(apply_word_maps(heard, nullptr, empty_map(), keywords)),
        keywords);
    acc.right_mapped += keywords_right(
        prompt,
        interpreted_texts(apply_word_maps(heard, &map, generic ? *generic : empty_map(), keywords)),
        keywords);
  }
  return acc;
}

}  // namespace

// ---- Keywords ---------------------------------------------------------------------------------

const std::vector<KeywordClass>& default_keyword_classes() {
  // Table 6-1's classes (action, object, place, direction) and the properties 6.2.4.2 says are
  // spoken (colour, type), with the demonstratives that bind pointing (6.2.3), yes/no for the
  // dialogue's questions and the digits. Multi-word actions are split ("pick up", "go to").
  static const std::vector<KeywordClass> kClasses = {
      {"actions",
       {"pick", "put", "give", "bring", "take", "fetch", "turn", "go", "move", "come", "stop",
        "follow", "find", "look", "open", "close"}},
      {"object_types",
       {"cup", "mug", "bowl", "plate", "box", "bottle", "glass", "can", "apple", "banana", "book",
        "ball", "phone", "remote", "pen", "spoon", "fork", "knife", "chair"}},
      {"colours",
       {"red", "green", "blue", "yellow", "orange", "purple", "pink", "brown", "black", "white",
        "grey", "gray", "cyan"}},
      {"places",
       {"kitchen", "table", "floor", "door", "bedroom", "bathroom", "sofa", "shelf", "corner",
        "centre", "center"}},
      {"directions", {"left", "right", "forward", "backward", "back", "up", "down", "on", "off"}},
      {"demonstratives", {"this", "that", "these", "those", "here", "there"}},
      {"yes_no", {"yes", "no"}},
      {"digits", {"zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"}},
  };
  return kClasses;
}

std::set<std::string> default_keywords() {
  std::set<std::string> out;
  for (const auto& c : default_keyword_classes()) out.insert(c.words.begin(), c.words.end());
  return out;
}

std::string normalize_word(std::string_view word) {
  std::string w;
  w.reserve(word.size());
  for (char c : word) w.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  // "read(2)": a dictionary's pronunciation variant, not part of the word.
  if (w.size() >= 3 && w.back() == ')') {
    const auto open = w.rfind('(');
    if (open != std::string::npos && open > 0 && open + 2 < w.size() &&
        std::all_of(w.begin() + static_cast<std::ptrdiff_t>(open) + 1, w.end() - 1,
                    [](unsigned char c) { return std::isdigit(c) != 0; }))
      w.resize(open);
  }
  return w;
}

std::vector<std::string> split_words(std::string_view sentence) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : sentence) {
    const auto u = static_cast<unsigned char>(c);
    if (std::isalnum(u) || c == '\'') {
      cur.push_back(static_cast<char>(std::tolower(u)));
    } else if (!cur.empty()) {
      out.push_back(std::move(cur));
      cur.clear();
    }
  }
  if (!cur.empty()) out.push_back(std::move(cur));
  return out;
}

// ---- Maps -------------------------------------------------------------------------------------

Result<WordMap> parse_word_map_table(std::string_view text, std::string_view name) {
  const std::string where(name);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(where + ": not JSON: " + e.what());
  }
  if (!j.is_object() || j.value("format", "") != kTableFormat)
    return Status::InvalidArgument(where + ": format is not \"" + kTableFormat + "\"", "/format");
  const auto it = j.find("entries");
  if (it == j.end() || !it->is_array())
    return Status::InvalidArgument(where + ": entries is not an array", "/entries");
  WordMap map;
  for (std::size_t i = 0; i < it->size(); ++i) {
    const auto& e = (*it)[i];
    const std::string at = "/entries/" + std::to_string(i);
    std::string words[2];
    const char* keys[2] = {"heard", "intended"};
    for (int k = 0; k < 2; ++k) {
      const auto f = e.is_object() ? e.find(keys[k]) : e.end();
      if (!e.is_object() || f == e.end() || !f->is_string())
        return Status::InvalidArgument(where + ": " + at + " has no string " + keys[k],
                                       at + "/" + keys[k]);
      words[k] = normalize_word(f->get<std::string>());
      const auto split = split_words(words[k]);
      if (split.size() != 1 || split[0] != words[k])
        return Status::InvalidArgument(
            where + ": " + at + "/" + keys[k] + " \"" + words[k] + "\" is not one word",
            at + "/" + keys[k]);
    }
    if (words[0] == words[1])
      return Status::InvalidArgument(where + ": " + at + " maps \"" + words[0] + "\" to itself",
                                     at);
    if (map.count(words[0]))
      return Status::InvalidArgument(where + ": " + at + " maps \"" + words[0] + "\" a second time",
                                     at + "/heard");
    map[words[0]] = WordMapEntry{words[1], 0, 0, "generic", 0, 0};
  }
  return map;
}

const WordMap& builtin_generic_word_map() {
  static const WordMap kMap = [] {
    for (const EmbeddedFile* f = kEmbeddedFusionModels; f->name != nullptr; ++f) {
      if (std::string_view(f->name) != kGenericTableFile) continue;
      auto r = parse_word_map_table(f->text, kGenericTableFile);
      if (!r.ok()) throw std::logic_error("embedded " + r.status().to_string());
      return std::move(r).value();
    }
    throw std::logic_error(std::string("embedded fusion model ") + kGenericTableFile +
                           " is missing");
  }();
  return kMap;
}

// ---- Alignment --------------------------------------------------------------------------------

std::string_view to_string(AlignOp op) {
  switch (op) {
    case AlignOp::kMatch:
      return "match";
    case AlignOp::kSubstitute:
      return "substitute";
    case AlignOp::kDelete:
      return "delete";
    case AlignOp::kInsert:
      return "insert";
  }
  return "?";
}

double word_similarity(std::string_view a, std::string_view b) {
  const std::size_t longer = std::max(a.size(), b.size());
  if (longer == 0) return 1.0;
  return 1.0 - static_cast<double>(char_distance(a, b)) / static_cast<double>(longer);
}

std::vector<WordAlignment> align_words(const std::vector<std::string>& prompt,
                                       const std::vector<std::string>& heard) {
  const std::size_t n = prompt.size(), m = heard.size();
  struct Cell {
    int edits = 0;
    int similarity = 0;  // total over aligned pairs, thousandths
    AlignOp from = AlignOp::kMatch;
  };
  std::vector<std::vector<Cell>> d(n + 1, std::vector<Cell>(m + 1));
  auto better = [](int edits, int sim, const Cell& c) {
    return edits < c.edits || (edits == c.edits && sim > c.similarity);
  };
  for (std::size_t i = 0; i <= n; ++i) {
    for (std::size_t j = 0; j <= m; ++j) {
      if (i == 0 && j == 0) continue;
      Cell& c = d[i][j];
      bool set = false;
      if (i > 0 && j > 0) {
        const bool same = prompt[i - 1] == heard[j - 1];
        c.edits = d[i - 1][j - 1].edits + (same ? 0 : 1);
        c.similarity = d[i - 1][j - 1].similarity +
                       (same ? 1000 : similarity_milli(prompt[i - 1], heard[j - 1]));
        c.from = same ? AlignOp::kMatch : AlignOp::kSubstitute;
        set = true;
      }
      if (i > 0) {
        const Cell& p = d[i - 1][j];
        if (!set || better(p.edits + 1, p.similarity, c)) {
          c = {p.edits + 1, p.similarity, AlignOp::kDelete};
          set = true;
        }
      }
      if (j > 0) {
        const Cell& p = d[i][j - 1];
        if (!set || better(p.edits + 1, p.similarity, c))
          c = {p.edits + 1, p.similarity, AlignOp::kInsert};
      }
    }
  }
  std::vector<WordAlignment> out;
  std::size_t i = n, j = m;
  while (i > 0 || j > 0) {
    const AlignOp op = d[i][j].from;
    if (op == AlignOp::kMatch || op == AlignOp::kSubstitute) {
      --i;
      --j;
      out.push_back({op, static_cast<int>(i), static_cast<int>(j)});
    } else if (op == AlignOp::kDelete) {
      --i;
      out.push_back({op, static_cast<int>(i), -1});
    } else {
      --j;
      out.push_back({op, -1, static_cast<int>(j)});
    }
  }
  std::reverse(out.begin(), out.end());
  return out;
}

// ---- Learning ---------------------------------------------------------------------------------

std::vector<SpokenWordEvent> spoken_words(const std::vector<std::string>& words) {
  std::vector<SpokenWordEvent> out;
  out.reserve(words.size());
  for (const auto& w : words) out.push_back({w, 1.0, 0, 0});
  return out;
}

nlohmann::json WordMapLearning::to_json() const {
  nlohmann::json j;
  j["entries"] = nlohmann::json::array();
  for (const auto& e : entries) j["entries"].push_back(e);
  j["counts"] = nlohmann::json::array();
  for (const auto& c : counts)
    j["counts"].push_back({{"heard", c.heard}, {"of", c.of}, {"stood_for", c.stood_for}});
  j["pairs"] = nlohmann::json::array();
  for (const auto& p : pairs) {
    nlohmann::json al = nlohmann::json::array();
    for (const auto& a : p.alignment)
      al.push_back({{"op", to_string(a.op)},
                    {"prompt", a.prompt >= 0 ? nlohmann::json(p.prompt[a.prompt]) : nullptr},
                    {"heard", a.heard >= 0 ? nlohmann::json(p.heard[a.heard]) : nullptr}});
    j["pairs"].push_back({{"prompt", p.prompt},
                          {"heard", p.heard},
                          {"alignment", std::move(al)},
                          {"keywords", p.keywords},
                          {"right_raw", p.right_raw},
                          {"right_mapped", p.right_mapped}});
  }
  j["keywords"] = keywords;
  j["right_raw"] = right_raw;
  j["right_mapped"] = right_mapped;
  j["accuracy_raw"] = keywords ? nlohmann::json(double(right_raw) / keywords) : nullptr;
  j["accuracy_mapped"] = keywords ? nlohmann::json(double(right_mapped) / keywords) : nullptr;
  return j;
}

Result<WordMapLearning> learn_word_map(const std::vector<TrainingPair>& pairs,
                                       const std::set<std::string>& keywords,
                                       const WordMapLearnOptions& options) {
  if (options.min_count < 1)
    return Status::InvalidArgument("word map learning: min_count must be at least 1", "min_count");
  if (!(options.min_share > 0 && options.min_share <= 1))
    return Status::InvalidArgument("word map learning: min_share must be in (0, 1]", "min_share");

  WordMapLearning out;
  std::map<std::string, HeardWordCount> counts;
  for (const auto& pair : pairs) {
    TrainingPairReport r;
    r.prompt = normalized(pair.prompt);
    r.heard = texts_of(pair.heard);
    r.alignment = align_words(r.prompt, r.heard);
    for (const auto& a : r.alignment) {
      if (a.heard < 0 || pair.heard[a.heard].confidence < options.min_confidence) continue;
      HeardWordCount& c = counts[r.heard[a.heard]];
      ++c.of;
      ++c.stood_for[a.prompt >= 0 ? r.prompt[a.prompt] : std::string()];
    }
    out.pairs.push_back(std::move(r));
  }

  if (options.clear_first) {
    ProfileWordMap clear;
    clear.op = "clear";
    clear.trained_from = options.trained_from;
    out.entries.push_back(clear);
  }
  for (auto& [heard, c] : counts) {
    c.heard = heard;
    const bool heard_is_keyword = keywords.count(heard) > 0;
    if (heard_is_keyword) {
      if (options.keyword_remap == KeywordRemap::kNever) continue;
      if (options.keyword_remap == KeywordRemap::kWhenNeverCorrect && c.stood_for.count(heard))
        continue;
    }
    const std::string* best = nullptr;
    int best_n = 0;
    for (const auto& [intended, n] : c.stood_for) {  // alphabetical: ties keep the first
      if (intended == heard || !keywords.count(intended)) continue;
      if (n > best_n) {
        best = &intended;
        best_n = n;
      }
    }
    if (best == nullptr || best_n < options.min_count) continue;
    if (static_cast<double>(best_n) < options.min_share * static_cast<double>(c.of) - 1e-9)
      continue;
    ProfileWordMap set;
    set.op = "set";
    set.heard = heard;
    set.intended = *best;
    set.count = best_n;
    set.of = c.of;
    set.trained_from = options.trained_from;
    out.entries.push_back(set);
  }
  for (auto& [_, c] : counts) out.counts.push_back(std::move(c));

  // Keyword accuracy on the training data itself, before and after the learned map.
  const WordMap learned = word_map_from_entries(out.entries);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    TrainingPairReport& r = out.pairs[i];
    for (const auto& w : r.prompt) r.keywords += keywords.count(w) ? 1 : 0;
    r.right_raw = keywords_right(
        r.prompt,
        interpreted_texts(apply_word_maps(pairs[i].heard, nullptr, empty_map(), keywords)),
        keywords);
    r.right_mapped = keywords_right(
        r.prompt, interpreted_texts(apply_word_map(pairs[i].heard, learned, keywords)), keywords);
    out.keywords += r.keywords;
    out.right_raw += r.right_raw;
    out.right_mapped += r.right_mapped;
  }
  return out;
}

WordMap word_map_from_entries(const std::vector<ProfileWordMap>& entries) {
  WordMap map;
  for (const auto& e : entries) {
    const std::string heard = normalize_word(e.heard);
    if (e.op == "clear") {
      map.clear();
    } else if (e.op == "remove") {
      map.erase(heard);
    } else if (e.op == "set") {
      const std::string intended = normalize_word(e.intended);
      if (heard.empty() || intended.empty() || heard == intended) continue;
      map[heard] = WordMapEntry{intended, e.count, e.of, e.trained_from, 0, 0};
    }
  }
  return map;
}

// ---- Applying ---------------------------------------------------------------------------------

nlohmann::json Interpretation::to_json() const {
  nlohmann::json w = nlohmann::json::array();
  for (const auto& x : words)
    w.push_back({{"text", x.text},
                 {"mapped_from", x.mapped_from},
                 {"map", x.map},
                 {"confidence", x.confidence},
                 {"start", x.start},
                 {"end", x.end},
                 {"heard", x.heard}});
  nlohmann::json ig = nlohmann::json::array();
  for (const auto& x : ignored) ig.push_back(x);
  return {{"words", std::move(w)}, {"ignored", std::move(ig)}, {"mapped", mapped}};
}

Interpretation apply_word_maps(const std::vector<SpokenWordEvent>& words, const WordMap* person,
                               const WordMap& generic, const std::set<std::string>& keywords) {
  Interpretation out;
  for (std::size_t i = 0; i < words.size(); ++i) {
    const SpokenWordEvent& w = words[i];
    const std::string t = normalize_word(w.text);
    InterpretedWord iw{t, "", "", w.confidence, w.start, w.end, static_cast<int>(i)};
    auto mapped_by = [&](const WordMap* m) -> const WordMapEntry* {
      if (m == nullptr) return nullptr;
      auto it = m->find(t);
      return it != m->end() && keywords.count(it->second.intended) ? &it->second : nullptr;
    };
    if (const WordMapEntry* e = mapped_by(person)) {
      iw.text = e->intended;
      iw.mapped_from = t;
      iw.map = "person";
    } else if (keywords.count(t)) {
      // heard as is
    } else if (const WordMapEntry* g = mapped_by(&generic)) {
      iw.text = g->intended;
      iw.mapped_from = t;
      iw.map = "generic";
    } else {
      out.ignored.push_back(w);
      continue;
    }
    if (!iw.mapped_from.empty()) ++out.mapped;
    out.words.push_back(std::move(iw));
  }
  return out;
}

Interpretation apply_word_map(const std::vector<SpokenWordEvent>& words, const WordMap& map,
                              const std::set<std::string>& keywords) {
  return apply_word_maps(words, &map, empty_map(), keywords);
}

std::vector<std::string> interpreted_texts(const Interpretation& interpretation) {
  std::vector<std::string> out;
  out.reserve(interpretation.words.size());
  for (const auto& w : interpretation.words) out.push_back(w.text);
  return out;
}

// ---- The projection ---------------------------------------------------------------------------

WordMaps::WordMaps() : WordMaps(builtin_generic_word_map()) {}
WordMaps::WordMaps(WordMap generic) : generic_(std::move(generic)) {}

bool WordMaps::folds(const Event& e) { return e.type == kProfileWordMap || e.type == kUserErased; }

void WordMaps::apply(const Event& e, std::vector<Event>*) {
  if (!folds(e)) return;
  const std::string uid = e.user_id.value_or("");
  if (e.type == kUserErased) {
    if (users_.erase(event_user_id(e)) > 0) ++changes_;
    return;
  }
  if (uid.empty()) {
    ++ignored_;
    return;
  }
  ProfileWordMap p;
  try {
    p = e.payload.get<ProfileWordMap>();
  } catch (const nlohmann::json::exception&) {
    ++ignored_;  // the catalogue validated the payload; only a foreign schema version gets here
    return;
  }
  const std::string heard = normalize_word(p.heard);
  if (p.op == "clear") {
    if (users_.erase(uid) > 0) ++changes_;
  } else if (p.op == "remove") {
    auto u = users_.find(uid);
    if (u == users_.end() || u->second.erase(heard) == 0) return;
    if (u->second.empty()) users_.erase(u);
    ++changes_;
  } else if (p.op == "set") {
    const std::string intended = normalize_word(p.intended);
    if (heard.empty() || intended.empty() || heard == intended) {
      ++ignored_;
      return;
    }
    users_[uid][heard] =
        WordMapEntry{intended, p.count, p.of, p.trained_from, e.seq, e.occurred_at};
    ++changes_;
  } else {
    ++ignored_;
  }
}

const WordMap& WordMaps::map_for(const std::string& user_id) const {
  auto u = users_.find(user_id);
  return u == users_.end() ? empty_map() : u->second;
}

nlohmann::json WordMaps::user_json(const std::string& user_id) const {
  nlohmann::json entries = nlohmann::json::array();
  for (const auto& [heard, e] : map_for(user_id)) entries.push_back(entry_json(heard, e));
  return {{"entries", std::move(entries)}};
}

Interpretation WordMaps::interpret(const std::string& user_id,
                                   const std::vector<SpokenWordEvent>& words,
                                   const std::set<std::string>& keywords) const {
  auto u = users_.find(user_id);
  return apply_word_maps(words, u == users_.end() ? nullptr : &u->second, generic_, keywords);
}

nlohmann::json WordMaps::snapshot() const {
  nlohmann::json users = nlohmann::json::object();
  for (const auto& [uid, _] : users_) users[uid] = user_json(uid);
  nlohmann::json generic = nlohmann::json::array();
  for (const auto& [heard, e] : generic_)
    generic.push_back({{"heard", heard}, {"intended", e.intended}});
  return {{"users", std::move(users)},
          {"generic", {{"entries", std::move(generic)}}},
          {"changes", changes_},
          {"ignored", ignored_}};
}

Status WordMaps::restore(const nlohmann::json& s) {
  try {
    std::map<std::string, WordMap> users;
    for (const auto& [uid, u] : s.at("users").items()) {
      WordMap& m = users[uid];
      for (const auto& j : u.at("entries"))
        m[j.at("heard").get<std::string>()] = WordMapEntry{j.at("intended").get<std::string>(),
                                                           j.at("count").get<int>(),
                                                           j.at("of").get<int>(),
                                                           j.at("trained_from").get<std::string>(),
                                                           j.at("seq").get<std::int64_t>(),
                                                           j.at("at").get<Micros>()};
      if (m.empty()) users.erase(uid);
    }
    const auto changes = s.at("changes").get<std::int64_t>();
    const auto ignored = s.at("ignored").get<std::int64_t>();
    users_ = std::move(users);
    changes_ = changes;
    ignored_ = ignored;
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("word_maps snapshot: ") + e.what());
  }
  return Status::Ok();
}

// ---- Evaluation -------------------------------------------------------------------------------

int keywords_right(const std::vector<std::string>& prompt,
                   const std::vector<std::string>& interpreted,
                   const std::set<std::string>& keywords) {
  // Longest common subsequence of the prompt's keywords and the interpreted keywords.
  std::vector<std::string> a, b;
  for (const auto& w : prompt)
    if (keywords.count(normalize_word(w))) a.push_back(normalize_word(w));
  for (const auto& w : interpreted)
    if (keywords.count(normalize_word(w))) b.push_back(normalize_word(w));
  std::vector<int> prev(b.size() + 1, 0), cur(b.size() + 1, 0);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = a[i - 1] == b[j - 1] ? prev[j - 1] + 1 : std::max(prev[j], cur[j - 1]);
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

nlohmann::json WordMapEvaluation::to_json() const {
  nlohmann::json learned = nlohmann::json::array();
  for (const auto& e : learning.entries)
    if (e.op == "set")
      learned.push_back(
          {{"heard", e.heard}, {"intended", e.intended}, {"count", e.count}, {"of", e.of}});
  return {{"learned", std::move(learned)},
          {"train", accuracy_json(train)},
          {"test", accuracy_json(test)}};
}

Result<WordMapEvaluation> evaluate_word_map(const std::vector<WordTrial>& train,
                                            const std::vector<WordTrial>& test,
                                            const std::set<std::string>& keywords,
                                            const WordMapLearnOptions& options,
                                            const WordMap* generic) {
  std::vector<TrainingPair> pairs;
  pairs.reserve(train.size());
  for (const auto& t : train) pairs.push_back({t.prompt, spoken_words(t.heard)});
  auto learned = learn_word_map(pairs, keywords, options);
  if (!learned.ok()) return learned.status();
  WordMapEvaluation out;
  out.learning = std::move(learned).value();
  const WordMap map = word_map_from_entries(out.learning.entries);
  out.train = accuracy_on(train, map, generic, keywords);
  out.test = accuracy_on(test, map, generic, keywords);
  return out;
}

LearnedWordMapper::LearnedWordMapper(std::set<std::string> keywords, WordMapLearnOptions options,
                                     const WordMap* generic)
    : keywords_(std::move(keywords)), options_(std::move(options)), generic_(generic) {}

void LearnedWordMapper::train(
    const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>>& pairs) {
  std::vector<TrainingPair> training;
  training.reserve(pairs.size());
  for (const auto& [prompt, heard] : pairs) training.push_back({prompt, spoken_words(heard)});
  auto r = learn_word_map(training, keywords_, options_);
  map_.clear();
  learning_ = {};
  status_ = r.status();
  if (!r.ok()) return;
  learning_ = std::move(r).value();
  map_ = word_map_from_entries(learning_.entries);
}

std::vector<std::string> LearnedWordMapper::apply(const std::vector<std::string>& heard) const {
  return interpreted_texts(
      apply_word_maps(spoken_words(heard), &map_, generic_ ? *generic_ : empty_map(), keywords_));
}

}  // namespace hri
