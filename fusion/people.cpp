#include "fusion/people.h"

#include <algorithm>
#include <cctype>

#include "fusion/event_user.h"
#include "storage/events/dialogue_events.h"
#include "storage/events/pointing_events.h"
#include "storage/events/sensing_events.h"
#include "storage/events/speech_events.h"

namespace hri {

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(FaceRecord, template_text, template_version, source,
                                                quality, image_kept, seq, at)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(Person, user_id, name, height_m, consent,
                                                enrolled_via, enrolled_seq, enrolled_at, faces,
                                                fusion_weights, language, notes, alignment_pattern,
                                                lag_ms, asked_objects, asked_actions,
                                                identifications, last_seen)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(Presence, user_id, status, method, score, height_m,
                                                at)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(IdentityQuestion, kind, person_id, asking,
                                                candidates, face_id, height_m, name, attempts, turn,
                                                deadline)

namespace {

using json = nlohmann::json;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A personal string field as read: the text, or "" when it was erased ({"$erased": true}) or is
// not a string.
std::string personal_text(const json& p, const char* field) {
  auto it = p.find(field);
  return it != p.end() && it->is_string() ? it->get<std::string>() : "";
}

// The words of an utterance, lower case; none when they were erased.
std::vector<std::string> utterance_words(const json& p) {
  std::vector<std::string> out;
  auto it = p.find("words");
  if (it == p.end() || !it->is_array()) return out;
  for (const auto& w : *it)
    if (w.is_object() && w.contains("text") && w["text"].is_string())
      out.push_back(lower(w["text"].get<std::string>()));
  return out;
}

bool has_any(const std::vector<std::string>& words, std::initializer_list<const char*> set) {
  for (const auto& w : words)
    for (const char* s : set)
      if (w == s) return true;
  return false;
}

bool says_yes(const std::vector<std::string>& w) {
  return has_any(w, {"yes", "yeah", "yep", "correct", "right", "sure", "okay", "ok"});
}
bool says_no(const std::vector<std::string>& w) {
  return has_any(w, {"no", "nope", "wrong", "not"});
}
bool asks_to_learn(const std::vector<std::string>& w) {
  return (has_any(w, {"learn", "remember"}) && has_any(w, {"face", "me"}));
}

Micros micros(double s) { return static_cast<Micros>(s * 1e6); }

constexpr char kProfileAlignment[] = "profile.alignment";  // the Dialogue issue's facet

}  // namespace

std::string name_from_answer(const std::vector<std::string>& words) {
  std::vector<std::string> w;
  for (const auto& x : words) w.push_back(lower(x));
  static const std::vector<std::vector<std::string>> lead_ins = {
      {"my", "name", "is"}, {"i", "am"},   {"i'm"}, {"call", "me"}, {"it's"},
      {"it", "is"},         {"this", "is"}};
  size_t start = 0;
  for (size_t i = 0; i < w.size(); ++i)
    for (const auto& li : lead_ins)
      if (i + li.size() <= w.size() && std::equal(li.begin(), li.end(), w.begin() + i))
        start = std::max(start, i + li.size());
  std::string name;
  for (size_t i = start; i < w.size(); ++i) {
    std::string part = w[i];
    if (part.empty() || part == "<unk>") continue;
    part[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(part[0])));
    name += (name.empty() ? "" : " ") + part;
  }
  return name;
}

People::People(PeopleOptions options) : options_(options) {}

const Person* People::find(const std::string& user_id) const {
  auto it = users_.find(user_id);
  return it == users_.end() ? nullptr : &it->second;
}

const Person* People::find_by_name(const std::string& name) const {
  const std::string n = lower(name);
  if (n.empty()) return nullptr;
  for (const auto& [id, p] : users_)
    if (lower(p.name) == n) return &p;
  return nullptr;
}

bool People::dialogue_waiting() const {
  return dialogue_asked_at_ > 0 && now_ - dialogue_asked_at_ < micros(options_.dialogue_wait_s);
}

std::optional<Micros> People::wake_at() const {
  if (question_) return question_->deadline;
  return std::nullopt;
}

void People::apply(const Event& e, std::vector<Event>* out) {
  now_ = std::max(now_, e.occurred_at);
  std::vector<Event> none;
  if (HandProfiles::folds(e)) hands_.apply(e, &none);
  if (WordMaps::folds(e)) words_.apply(e, &none);
  if (pointing_.apply(e)) ++changes_;
  const json& p = e.payload;
  if (!p.is_object()) return;
  const std::string uid = event_user_id(e);

  if (e.type == kUserEnrolled) {
    if (uid.empty() || erased_.count(uid)) return;  // an erased id is never reused
    Person& person = users_[uid];
    person.user_id = uid;
    person.name = personal_text(p, "name");
    person.height_m = p.value("height_m", 0.0);
    try {
      person.consent = p.value("consent", Consent{});
    } catch (const json::exception&) {
      person.consent = Consent{};
    }
    person.enrolled_via = p.value("source", "api");
    person.enrolled_seq = e.seq;
    person.enrolled_at = e.occurred_at;
    ++changes_;
    ++gallery_changes_;
    return;
  }
  if (e.type == kUserErased) {
    if (uid.empty()) return;
    users_.erase(uid);
    erased_[uid] = e.occurred_at;
    for (auto& [person, pr] : present_)
      if (pr.user_id == uid) pr = Presence{"", "unknown", "erased", 0, pr.height_m, e.occurred_at};
    if (question_ && question_->asking == uid) question_.reset();
    if (question_) {
      auto& c = question_->candidates;
      c.erase(std::remove(c.begin(), c.end(), uid), c.end());
    }
    ++changes_;
    ++gallery_changes_;
    return;
  }
  if (e.type == kProfilePerson) {
    auto it = users_.find(uid);
    if (it == users_.end()) return;  // nothing is kept about a person not enrolled
    Person& person = it->second;
    if (p.value("op", "set") == "replace") {
      person.height_m = 0;
      person.fusion_weights = json::object();
      person.language.clear();
      person.notes.clear();
    }
    if (p.contains("name")) person.name = personal_text(p, "name");
    if (p.contains("height_m")) person.height_m = p.value("height_m", 0.0);
    if (p.contains("fusion_weights") && p["fusion_weights"].is_object())
      person.fusion_weights = p["fusion_weights"];
    if (p.contains("language")) person.language = p.value("language", "");
    if (p.contains("notes")) person.notes = personal_text(p, "notes");
    ++changes_;
    ++gallery_changes_;
    return;
  }
  if (e.type == kProfileFace) {
    auto it = users_.find(uid);
    if (it == users_.end()) return;
    Person& person = it->second;
    const std::string op = p.value("op", "add");
    if (op == "clear") {
      person.faces.clear();
    } else if (op == "remove") {
      person.faces.erase(p.value("face_id", ""));
    } else {
      const std::string text = personal_text(p, "template");
      if (text.empty()) return;  // erased, or none
      std::string id = p.value("face_id", "");
      if (id.empty()) id = "f-" + std::to_string(e.seq);
      FaceRecord f;
      f.template_text = text;
      f.template_version = p.value("template_version", 1);
      f.source = p.value("source", "upload");
      f.quality = p.value("quality", 0.0);
      f.image_kept = p.contains("image");
      f.seq = e.seq;
      f.at = e.occurred_at;
      person.faces[id] = std::move(f);
    }
    ++changes_;
    ++gallery_changes_;
    return;
  }
  if (e.type == kProfileAlignment) {
    auto it = users_.find(uid);
    if (it == users_.end()) return;
    it->second.alignment_pattern = p.value("pattern", "");
    it->second.lag_ms = p.value("lag_ms", 0.0);
    ++changes_;
    return;
  }
  if (e.type == kCommandIssued) {
    dialogue_asked_at_ = 0;  // the dialogue's question was answered
    auto it = users_.find(uid);
    if (it == users_.end()) return;
    ++it->second.asked_actions[p.value("action", "")];
    if (p.contains("targets") && p["targets"].is_array())
      for (const auto& t : p["targets"])
        if (t.is_object() && t.value("kind", "") == "object" && !t.value("id", "").empty())
          ++it->second.asked_objects[t.value("id", "")];
    ++changes_;
    return;
  }
  if (e.type == kUserIdentified) {
    const std::string person = p.value("person_id", "");
    if (person.empty()) return;
    const bool first_sighting = !present_.count(person);
    Presence pr;
    pr.status = p.value("status", "unknown");
    pr.user_id = pr.status == "identified" ? uid : "";
    pr.method = p.value("method", "");
    pr.score = p.value("score", 0.0);
    pr.height_m = p.value("height_m", 0.0);
    pr.at = e.occurred_at;
    present_[person] = pr;
    if (auto it = users_.find(pr.user_id); it != users_.end()) {
      ++it->second.identifications;
      it->second.last_seen = e.occurred_at;
    }
    ++changes_;
    if (e.source != "reducer:people") identity_reported(e, out, first_sighting);
    return;
  }
  if (e.type == kPersonLeft) {
    const std::string person = p.value("person_id", "");
    present_.erase(person);
    if (question_ && question_->person_id == person) question_.reset();
    ++changes_;
    return;
  }
  if (e.type == kSpeechUtterance) {
    heard(e, out);
    return;
  }
  // The dialogue asked something since: the person answers the robot's latest question, so ours
  // is dropped, and none is asked while theirs waits (a "yes" must confirm one thing only).
  if (e.type == kDialoguePrompt && e.source != "reducer:people" &&
      p.value("awaits", "none") != "none") {
    question_.reset();
    dialogue_asked_at_ = e.occurred_at;
    return;
  }
  if (e.type == kCommandIssued || e.type == kCommandStop) dialogue_asked_at_ = 0;
  if (question_ && now_ >= question_->deadline) question_.reset();  // unanswered: let it go
}

void People::identity_reported(const Event& e, std::vector<Event>* out, bool first_sighting) {
  const json& p = e.payload;
  const std::string status = p.value("status", "");
  if (question_ || dialogue_waiting()) return;
  // A person who has just come into view: greet them by name, or offer to learn a stranger.
  if (first_sighting && status == "identified" && options_.greet) {
    const std::string user = event_user_id(e);
    if (const Person* who = find(user); who && !who->name.empty())
      say("Hello, " + who->name + ".", "greeting", user, e, out);
    return;
  }
  if (first_sighting && status == "unknown" && options_.offer_learning_on_sight) {
    question_ = IdentityQuestion{};
    question_->kind = "ask_consent";
    question_->person_id = p.value("person_id", "");
    question_->height_m = p.value("height_m", 0.0);  // kept with the name: the height cue
    ask("ask_consent", "yes_no",
        "Hello. I do not know you yet. May I learn your name and face, so that I recognise you "
        "next time? Please say yes or no.",
        "", e, out);
    return;
  }
  if (status != "ambiguous") return;
  IdentityQuestion q;
  q.kind = "confirm_identity";
  q.person_id = p.value("person_id", "");
  q.face_id = p.value("face_id", "");
  q.height_m = p.value("height_m", 0.0);
  if (p.contains("candidates") && p["candidates"].is_array())
    for (const auto& c : p["candidates"]) {
      const std::string id = c.is_object() ? c.value("user_id", "") : "";
      // Enrolled people only. (A name reads empty only in a replay after the person's erasure:
      // the question is then re-derived without it, and the replay counts it as erased.)
      if (find(id)) q.candidates.push_back(id);
    }
  if (q.candidates.empty()) return;  // nobody to ask about by name
  question_ = std::move(q);
  ask_next_candidate(e, out);
}

void People::ask_next_candidate(const Event& cause, std::vector<Event>* out) {
  IdentityQuestion& q = *question_;
  if (q.candidates.empty()) {
    settle("", "denied", "confirmed", cause, out);
    if (options_.offer_learning) {
      const std::string person = q.person_id;
      const double height = q.height_m;
      question_ = IdentityQuestion{};
      question_->kind = "ask_consent";
      question_->person_id = person;
      question_->height_m = height;
      ask("ask_consent", "yes_no",
          "I do not know you yet. May I learn your name and face, so that I recognise you? "
          "Please say yes or no.",
          "", cause, out);
    } else {
      question_.reset();
    }
    return;
  }
  q.asking = q.candidates.front();
  q.candidates.erase(q.candidates.begin());
  const Person* who = find(q.asking);
  ask("confirm_identity", "yes_no", "Are you " + (who ? who->name : q.asking) + "?", q.asking,
      cause, out);
}

void People::heard(const Event& e, std::vector<Event>* out) {
  const std::vector<std::string> words = utterance_words(e.payload);
  if (words.empty()) return;
  if (question_ && now_ >= question_->deadline) question_.reset();
  if (question_) {
    IdentityQuestion& q = *question_;
    if (q.kind == "confirm_identity") {
      if (says_yes(words)) {
        const std::string user = q.asking;
        settle(user, "identified", "confirmed", e, out);
        const Person* who = find(user);
        say("Hello, " + (who ? who->name : user) + ".", "greeting", user, e, out);
        question_.reset();
      } else if (says_no(words)) {
        ask_next_candidate(e, out);
      }
      return;
    }
    if (q.kind == "ask_consent") {
      if (says_yes(words)) {
        question_->kind = "ask_name";
        ask("ask_name", "name", "What is your name?", "", e, out);
      } else if (says_no(words)) {
        say("All right. I will not keep anything about you.", "status", "", e, out);
        question_.reset();
      }
      return;
    }
    if (q.kind == "ask_name") {
      // The recogniser may mishear a name: it is confirmed before anything is kept.
      const std::string name = name_from_answer(words);
      if (name.empty()) return;
      q.kind = "confirm_name";
      q.name = name;
      ++q.attempts;
      ask("confirm_name", "yes_no", "Is your name " + name + "?", "", e, out);
      return;
    }
    if (q.kind == "confirm_name") {
      if (says_no(words)) {
        if (q.attempts >= options_.name_attempts) {
          say("Sorry, I did not understand your name. A caregiver can add you.", "status", "", e,
              out);
          question_.reset();
          return;
        }
        q.kind = "ask_name";
        ask("ask_name", "name", "Sorry. What is your name?", "", e, out);
        return;
      }
      if (!says_yes(words)) return;
      const std::string name = q.name;
      const std::string person = q.person_id;
      const double height = q.height_m;
      question_.reset();
      if (const Person* same = find_by_name(name)) {
        say("I already know someone called " + name + ". A caregiver can add you instead.",
            "status", same->user_id, e, out);
        return;
      }
      const std::string uid = "u-" + std::to_string(e.seq);
      UserEnrolled en;
      en.user_id = uid;
      en.name = name;
      en.height_m = height;  // as measured when they were asked (0: not measured)
      en.source = "dialogue";
      en.consent.given_by = "self";
      en.consent.given_at = e.occurred_at;
      en.consent.recorded_by = "dialogue";
      en.consent.keeps = {"name", "face_templates"};
      Event d;
      d.type = kUserEnrolled;
      d.user_id = uid;
      d.payload = en;
      out->push_back(std::move(d));
      UserIdentified id;
      id.person_id = person;
      id.user_id = uid;
      id.status = "identified";
      id.method = "enrolled";
      id.score = 1;
      Event d2;
      d2.type = kUserIdentified;
      d2.user_id = uid;
      d2.payload = id;
      out->push_back(std::move(d2));
      say("Thank you, " + name + ". Please look at me while I learn your face.", "status", uid, e,
          out);
      return;
    }
    return;
  }
  if (!asks_to_learn(words) || dialogue_waiting()) return;
  // "learn my face": the person in view (the only one, or the one not yet known).
  std::string person;
  for (const auto& [pid, pr] : present_)
    if (person.empty() || pr.user_id.empty()) person = pid;
  if (person.empty()) {
    say("I cannot see you. Please stand in front of me.", "status", "", e, out);
    return;
  }
  const Presence& pr = present_.at(person);
  if (const Person* known = find(pr.user_id)) {
    say("I know you already, " + known->name + ".", "status", known->user_id, e, out);
    return;
  }
  question_ = IdentityQuestion{};
  question_->kind = "ask_consent";
  question_->person_id = person;
  question_->height_m = pr.height_m;
  ask("ask_consent", "yes_no",
      "May I keep your name and pictures of your face, so that I recognise you? Please say yes "
      "or no.",
      "", e, out);
}

void People::ask(const std::string& kind, const std::string& awaits, const std::string& text,
                 const std::string& named_user, const Event& cause, std::vector<Event>* out) {
  question_->turn = "id-" + std::to_string(cause.seq);
  question_->deadline = now_ + micros(options_.answer_timeout_s);
  Event d;
  d.type = kDialoguePrompt;
  if (!named_user.empty()) d.user_id = named_user;
  d.payload = {{"turn", question_->turn},
               {"kind", kind},
               {"awaits", awaits},
               {"text", text},
               {"reason", "identity of " + question_->person_id},
               {"candidates", question_->candidates}};
  out->push_back(std::move(d));
  say(text, "question", named_user, cause, out);
}

void People::say(const std::string& text, const std::string& kind, const std::string& named_user,
                 const Event&, std::vector<Event>* out) const {
  Event d;
  d.type = kRobotSay;
  if (!named_user.empty()) d.user_id = named_user;
  d.payload = RobotSay{text, kind, "", 0};
  out->push_back(std::move(d));
}

void People::settle(const std::string& user_id, const std::string& status,
                    const std::string& method, const Event&, std::vector<Event>* out) {
  UserIdentified id;
  id.person_id = question_ ? question_->person_id : "";
  id.face_id = question_ ? question_->face_id : "";
  id.user_id = user_id;
  id.status = status;
  id.method = method;
  id.score = status == "identified" ? 1.0 : 0.0;
  id.height_m = question_ ? question_->height_m : 0.0;
  Event d;
  d.type = kUserIdentified;
  if (!user_id.empty()) d.user_id = user_id;
  d.payload = id;
  out->push_back(std::move(d));
}

json People::user_json(const std::string& user_id) const {
  const Person* p = find(user_id);
  if (!p) return nullptr;
  json faces = json::array();
  for (const auto& [id, f] : p->faces)
    faces.push_back({{"face_id", id},
                     {"source", f.source},
                     {"quality", f.quality},
                     {"image_kept", f.image_kept},
                     {"template_version", f.template_version},
                     {"seq", f.seq},
                     {"at", f.at}});
  json present = json::array();
  for (const auto& [pid, pr] : present_)
    if (pr.user_id == user_id) present.push_back(pid);
  json pointing = json::array();
  const json pj = pointing_.to_json();
  if (pj.contains("users") && pj["users"].contains(user_id))
    pointing = pj["users"][user_id].value("counts", json::array());
  const json hands = hands_.user_json(user_id);
  return {{"user_id", p->user_id},
          {"name", p->name},
          {"height_m", p->height_m},
          {"consent", p->consent},
          {"enrolled_via", p->enrolled_via},
          {"enrolled_at", p->enrolled_at},
          {"enrolled_seq", p->enrolled_seq},
          {"faces", faces},
          {"fusion_weights", p->fusion_weights},
          {"language", p->language},
          {"notes", p->notes},
          {"alignment", p->alignment_pattern.empty()
                            ? json(nullptr)
                            : json{{"pattern", p->alignment_pattern}, {"lag_ms", p->lag_ms}}},
          {"asked", {{"objects", p->asked_objects}, {"actions", p->asked_actions}}},
          {"identifications", p->identifications},
          {"last_seen", p->last_seen},
          {"present_as", present},
          {"postures", hands.value("postures", json::array())},
          {"gestures", hands.value("gestures", json::array())},
          {"word_map", words_.user_json(user_id).value("entries", json::array())},
          {"pointing", pointing}};
}

json People::snapshot() const {
  json erased = json::object();
  for (const auto& [id, at] : erased_) erased[id] = at;
  std::vector<Event> none;
  return {{"users", users_},
          {"erased", erased},
          {"present", present_},
          {"question", question_ ? json(*question_) : json(nullptr)},
          {"now", now_},
          {"dialogue_asked_at", dialogue_asked_at_},
          {"hands", hands_.snapshot()},
          {"words", words_.snapshot()},
          {"pointing", pointing_.to_json()},
          {"changes", changes_},
          {"gallery_changes", gallery_changes_}};
}

Status People::restore(const json& j) {
  try {
    People r(options_);
    r.users_ = j.at("users").get<std::map<std::string, Person>>();
    r.erased_ = j.at("erased").get<std::map<std::string, Micros>>();
    r.present_ = j.at("present").get<std::map<std::string, Presence>>();
    if (!j.at("question").is_null()) r.question_ = j.at("question").get<IdentityQuestion>();
    r.now_ = j.at("now").get<Micros>();
    r.dialogue_asked_at_ = j.value("dialogue_asked_at", Micros{0});
    if (Status s = r.hands_.restore(j.at("hands")); !s.ok()) return s;
    if (Status s = r.words_.restore(j.at("words")); !s.ok()) return s;
    if (Status s = r.pointing_.from_json(j.at("pointing")); !s.ok()) return s;
    r.changes_ = j.at("changes").get<std::int64_t>();
    r.gallery_changes_ = j.at("gallery_changes").get<std::int64_t>();
    *this = std::move(r);
  } catch (const json::exception& e) {
    return Status::Corruption(std::string("people snapshot: ") + e.what());
  }
  return Status::Ok();
}

}  // namespace hri
