#include "fusion/dialogue.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "fusion/event_user.h"
#include "fusion/prs.h"
#include "storage/events/dialogue_events.h"
#include "storage/events/foundation_events.h"
#include "storage/events/hands_events.h"
#include "storage/events/sensing_events.h"
#include "storage/events/speech_events.h"

namespace hri {

namespace {

using nlohmann::json;

constexpr char kUserIdentified[] = "user.identified";  // the People issue's type
constexpr char kUserErased[] = "user.erased";
constexpr char kOperatorRequest[] = "operator.request";  // the Safety issue's type
constexpr char kProfilePerson[] = "profile.person";      // the People issue's type
// Cancel (fusion/dialogue.h): the words, and the posture the command table leaves unmapped.
constexpr char kCancelPosture[] = "fist";
constexpr Micros kSecond = 1000000;

Micros micros(double s) { return Micros(std::llround(s * 1e6)); }

// A deictic or hand gesture kept for alignment.
struct Buffered {
  std::int64_t seq = 0;
  std::string type;
  Micros at = 0;  // occurrence time
  json payload;
};
void to_json(json& j, const Buffered& b) {
  j = {{"seq", b.seq}, {"type", b.type}, {"at", b.at}, {"payload", b.payload}};
}
void from_json(const json& j, Buffered& b) {
  b.seq = j.at("seq").get<std::int64_t>();
  b.type = j.at("type").get<std::string>();
  b.at = j.at("at").get<Micros>();
  b.payload = j.at("payload");
}

// An utterance waiting for late gestures (or several, merged).
struct Waiting {
  std::vector<std::int64_t> seqs;
  std::vector<SpokenWordEvent> words;
  std::vector<SpokenWordEvent> rejected;
  std::string person, user;
  Micros start = 0, end = 0, deadline = 0;
  std::string gesture;  // the hand gesture's event type when a gesture started the wait
};
void to_json(json& j, const Waiting& w) {
  j = {{"seqs", w.seqs},     {"words", w.words},       {"rejected", w.rejected},
       {"person", w.person}, {"user", w.user},         {"start", w.start},
       {"end", w.end},       {"deadline", w.deadline}, {"gesture", w.gesture}};
}
void from_json(const json& j, Waiting& w) {
  w.seqs = j.at("seqs").get<std::vector<std::int64_t>>();
  w.words = j.at("words").get<std::vector<SpokenWordEvent>>();
  w.rejected = j.at("rejected").get<std::vector<SpokenWordEvent>>();
  w.person = j.at("person").get<std::string>();
  w.user = j.at("user").get<std::string>();
  w.start = j.at("start").get<Micros>();
  w.end = j.at("end").get<Micros>();
  w.deadline = j.at("deadline").get<Micros>();
  w.gesture = j.value("gesture", "");
}

struct PlaceValue {
  std::string kind;  // "" none | place | spot
  std::string name;  // place name
  double x = 0, y = 0, yaw_deg = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PlaceValue, kind, name, x, y, yaw_deg)

// The command being built over one or more turns of dialogue.
struct Pending {
  std::string turn;
  std::string action, how;  // how: spoken | posture | motion | inferred | robot_state
  std::string object;
  PlaceValue place;
  std::string direction;
  std::string awaiting;                 // "" | yes_no | object | place | direction | action
  std::vector<std::string> candidates;  // awaiting a choice among these
  std::string person, user;
  std::vector<std::int64_t> causes;
  std::vector<Buffered> gesture;  // the pointing gesture that chose the object (for learning)
  Micros asked_at = 0, deadline = 0;
  bool active() const { return !turn.empty(); }
};
void to_json(json& j, const Pending& p) {
  j = {{"turn", p.turn},         {"action", p.action},         {"how", p.how},
       {"object", p.object},     {"place", p.place},           {"direction", p.direction},
       {"awaiting", p.awaiting}, {"candidates", p.candidates}, {"person", p.person},
       {"user", p.user},         {"causes", p.causes},         {"gesture", p.gesture},
       {"asked_at", p.asked_at}, {"deadline", p.deadline}};
}
void from_json(const json& j, Pending& p) {
  p.turn = j.at("turn").get<std::string>();
  p.action = j.at("action").get<std::string>();
  p.how = j.at("how").get<std::string>();
  p.object = j.at("object").get<std::string>();
  p.place = j.at("place").get<PlaceValue>();
  p.direction = j.at("direction").get<std::string>();
  p.awaiting = j.at("awaiting").get<std::string>();
  p.candidates = j.at("candidates").get<std::vector<std::string>>();
  p.person = j.at("person").get<std::string>();
  p.user = j.at("user").get<std::string>();
  p.causes = j.at("causes").get<std::vector<std::int64_t>>();
  p.gesture = j.at("gesture").get<std::vector<Buffered>>();
  p.asked_at = j.at("asked_at").get<Micros>();
  p.deadline = j.at("deadline").get<Micros>();
}

// The command the robot is working on.
struct Running {
  std::string id, action, object;
  std::string status;  // issued | accepted | in_progress ("" when none runs)
  std::vector<CommandStep> steps;
  Micros issued_at = 0;  // event time of command.issued (timeouts count from it)
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(Running, id, action, object, status, steps,
                                                issued_at)

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

std::string fmt2(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

}  // namespace

struct Dialogue::State {
  WorldState world;
  PointingProfiles prefs;
  WordMaps word_maps;
  std::map<std::string, std::string> person_user;  // tracked person → user id
  // Tracked person → where their face was last seen (face.tracked, person.appeared; room
  // metres) and when: the speaker's viewpoint for "the cup on the left".
  std::map<std::string, std::pair<Point3, Micros>> seen_at;
  std::map<std::string, AlignmentPattern> patterns;  // user → alignment pattern
  // user → their own modality weights (profile.person fusion_weights, set by hand), over the
  // command table's for speech, pointing and gaze.
  std::map<std::string, FusionWeights> weights;
  std::vector<Buffered> deictic;  // pointing.vector, attention.vector
  std::vector<Buffered> hand;     // gesture.posture, gesture.motion
  std::map<std::string, std::pair<std::string, Micros>> last_posture;  // person → (name, at)
  std::optional<Waiting> waiting;
  Pending pending;
  Running running;
  std::string holding;
  // What each person (user id; "" for people not identified) has had issued, per action: the
  // inference's first guide when several actions fit.
  std::map<std::string, std::map<std::string, std::int64_t>> history;
  Micros now = 0;  // event time: the largest occurred_at seen
  std::int64_t decisions = 0;
};

Dialogue::Dialogue(std::shared_ptr<const CommandTable> table, DialogueOptions options)
    : table_(table ? std::move(table)
                   : std::shared_ptr<const CommandTable>(&CommandTable::builtin(),
                                                         [](const CommandTable*) {})),
      options_(options),
      s_(std::make_unique<State>()) {}

Dialogue::~Dialogue() = default;

namespace {
// When the running command times out (fusion/dialogue.h "Timeouts"), or nullopt.
std::optional<Micros> command_deadline(const Dialogue::State& s, const DialogueOptions& o) {
  if (s.running.status.empty() || s.running.issued_at == 0) return std::nullopt;
  const double bound = s.running.status == "issued" ? o.accept_timeout_s : o.done_timeout_s;
  if (bound <= 0) return std::nullopt;
  return s.running.issued_at + static_cast<Micros>(bound * 1e6);
}
}  // namespace

std::optional<Micros> Dialogue::wake_at() const {
  std::optional<Micros> w;
  if (s_->waiting) w = s_->waiting->deadline;
  if (auto t = command_deadline(*s_, options_)) w = w ? std::min(*w, *t) : *t;
  if (s_->pending.active() && s_->pending.deadline > 0)
    w = w ? std::min(*w, s_->pending.deadline) : s_->pending.deadline;
  return w;
}

// ---- The decision procedure -------------------------------------------------------------------

namespace {

// What one decision works from.
struct Evidence {
  std::vector<InterpretedWord> words;
  std::vector<std::string> ignored;
  Interpretation interpretation;
  std::string person, user, trigger;
  Micros start = 0, end = 0;  // the utterance's span (or the gesture's time)
  std::vector<std::int64_t> causes;
  bool answer_only_gesture = false;  // a pointing with no words, answering a question
};

struct Decision {
  ClassDecision action, object, place, direction;
  PlaceValue spot;  // the coupled floor spot, when one
  json alignment = json::array();
  std::vector<Buffered> object_gesture;
  bool yes = false, no = false;
  bool object_mentioned = false, place_mentioned = false;
};

class DialogueImpl {
 public:
  DialogueImpl(const CommandTable& t, const DialogueOptions& o, Dialogue::State& s,
               std::vector<Event>* out, const Event& e)
      : table_(t), o_(o), s_(s), out_(out), e_(e) {}

  void run();

 private:
  // Inputs.
  void on_utterance();
  void on_hand_gesture();
  void on_deictic_answer();
  void on_lifecycle();
  void on_person_left();
  // The question is dropped; robot.status says before + what it awaited + after.
  void drop_question(const std::string& before, const std::string& after);
  void check_deadlines();

  // Deciding.
  std::set<std::string> keywords() const;
  Evidence evidence_from(const Waiting& w);
  std::optional<Point3> speaker_at(const Evidence& ev) const;
  Decision fuse(const Evidence& ev, const Pending* answering);
  FusionWeights weights_for(const std::string& user) const;  // the person's own, or the table's
  void decide(const Evidence& ev);
  void advance(Decision& d, const Evidence& ev, const std::string& rule_in);
  std::vector<std::vector<Buffered>> pointing_gestures(const std::string& person) const;

  // Outputs.
  void emit(const std::string& type, json payload, std::vector<std::int64_t> causes = {},
            const std::string& user = "");
  void say(const std::string& text, const std::string& kind, const std::vector<std::int64_t>& c,
           const std::string& user = "");
  void prompt(const std::string& kind, const std::string& awaits, const std::string& cls,
              const std::vector<std::string>& candidates, const std::string& text,
              const std::string& reason);
  void status(const std::string& state, const std::string& text, bool speak);
  void stop(const std::string& mode, const std::string& trigger, double confidence);
  // Cancels the running command (command.cancelled, distinct from stop: the robot abandons the
  // task where it is, no stop manoeuvre), or drops the conversation when none runs.
  // keep_waiting: words waiting for a late gesture are not dropped (a cancel posture: a hand
  // misread as a fist while the person speaks a new command must not swallow the command).
  void cancel(const std::string& mode, const std::string& trigger, bool keep_waiting = false);
  void issue(bool confirmed);
  void result(const Decision& d, const Evidence& ev, const std::string& outcome,
              const std::string& rule, const std::string& summary);

  // Words.
  std::string describe_object(const std::string& id) const;
  std::string describe_place(const PlaceValue& p) const;
  std::string command_text(const ActionDef& a) const;
  std::string question_for(const ActionDef& a, CommandClass c, bool asking = true) const;

  std::string user_of(const std::string& person, const std::string& user) const {
    if (!user.empty()) return user;
    auto it = s_.person_user.find(person);
    return it == s_.person_user.end() ? "" : it->second;
  }
  bool running() const { return !s_.running.status.empty(); }

  const CommandTable& table_;
  const DialogueOptions& o_;
  Dialogue::State& s_;
  std::vector<Event>* out_;
  const Event& e_;
  std::string departed_;  // on person.left: who left (asked nothing more)
};

}  // namespace

void Dialogue::apply(const Event& e, std::vector<Event>* out) {
  DialogueImpl(*table_, options_, *s_, out, e).run();
}

void DialogueImpl::run() {
  s_.now = std::max(s_.now, e_.occurred_at);
  // Folds that only change state.
  s_.world.apply(e_);
  s_.prefs.apply(e_);
  if (WordMaps::folds(e_)) {
    std::vector<Event> none;
    s_.word_maps.apply(e_, &none);
  }
  const json& p = e_.payload;
  if (e_.type == kUserIdentified && p.is_object()) {
    const std::string person = p.value("person_id", "");
    const std::string user = event_user_id(e_);
    if (!person.empty()) {
      if (user.empty() || user == "unknown")
        s_.person_user.erase(person);
      else
        s_.person_user[person] = user;
    }
  }
  if ((e_.type == kFaceTracked || e_.type == kPersonAppeared) && p.is_object() &&
      p.contains("position")) {
    const std::string person = p.value("person_id", "");
    if (!person.empty()) s_.seen_at[person] = {p.at("position").get<Point3>(), e_.occurred_at};
  }
  if (e_.type == kProfilePerson && p.is_object()) {
    const std::string user = event_user_id(e_);
    if (p.value("op", "set") == "replace") s_.weights.erase(user);
    if (!user.empty() && p.contains("fusion_weights") && p["fusion_weights"].is_object()) {
      const json& fw = p["fusion_weights"];
      FusionWeights w = weights_for(user);
      w.speech = fw.value("speech", w.speech);
      w.pointing = fw.value("pointing", w.pointing);
      w.gaze = fw.value("gaze", w.gaze);
      s_.weights[user] = w;
    }
  }
  if (e_.type == kUserErased) {
    const std::string user = event_user_id(e_);
    s_.weights.erase(user);
    s_.patterns.erase(user);
    s_.history.erase(user);
    for (auto it = s_.person_user.begin(); it != s_.person_user.end();)
      it = it->second == user ? s_.person_user.erase(it) : std::next(it);
  }
  if (e_.type == kProfileAlignment && p.is_object()) {
    const std::string user = event_user_id(e_);
    if (!user.empty()) {
      AlignmentPattern a;
      a.pattern = p.value("pattern", "simultaneous");
      a.lag_s = p.value("lag_ms", 0.0) / 1000.0;
      s_.patterns[user] = a;
    }
  }
  if (e_.type == kOperatorRequest && p.is_object() && p.value("action", "") == "stop") {
    stop("api", p.value("by", "api"), 1.0);
    return;
  }
  if (e_.type == kOperatorRequest && p.is_object() && p.value("action", "") == "cancel") {
    cancel("api", p.value("by", "api"));
    return;
  }
  if (e_.type == kServerStarted) {  // a restart forgets the conversation, not the robot's state
    s_.waiting.reset();
    s_.pending = Pending{};
    emit(kRobotStatus, RobotStatus{running() ? "working" : "waiting", s_.running.id, s_.holding,
                                   running() ? "working on the task" : "waiting for a command"});
  }

  // Gestures are buffered first: one that pushes event time past a deadline is still evidence.
  const bool deictic = e_.type == kPointingVector || e_.type == kAttentionVector;
  if (deictic && p.is_object()) s_.deictic.push_back({e_.seq, e_.type, e_.occurred_at, p});
  const bool hand = e_.type == kGesturePosture || e_.type == kGestureMotion;

  // Before the deadlines: a gesture of someone who has gone is no command to ask them about.
  if (e_.type == kPersonLeft && p.is_object()) on_person_left();
  check_deadlines();

  if (e_.type == kSpeechUtterance) on_utterance();
  if (hand && p.is_object()) on_hand_gesture();
  if (deictic) on_deictic_answer();
  if (e_.type == kCommandAccepted || e_.type == kCommandProgress || e_.type == kCommandDone ||
      e_.type == kCommandFailed || e_.type == kCommandCancelled)
    on_lifecycle();

  // Forget what no decision can use any more.
  const Micros horizon = s_.now - micros(o_.buffer_s);
  auto old = [&](const Buffered& b) { return b.at < horizon; };
  s_.deictic.erase(std::remove_if(s_.deictic.begin(), s_.deictic.end(), old), s_.deictic.end());
  s_.hand.erase(std::remove_if(s_.hand.begin(), s_.hand.end(), old), s_.hand.end());
  // A posture older than the horizon by posture_repeat_s can make no later one a repeat (one
  // reported up to buffer_s late still compares with it as before); people who left go with it.
  const Micros posture_horizon = horizon - micros(o_.posture_repeat_s);
  std::erase_if(s_.last_posture,
                [&](const auto& kv) { return kv.second.second < posture_horizon; });
}

void DialogueImpl::on_person_left() {
  departed_ = e_.payload.value("person_id", "");
  if (departed_.empty()) return;
  s_.seen_at.erase(departed_);
  // A question put to them is dropped at once, not after answer_timeout_s.
  if (s_.pending.active() && s_.pending.person == departed_)
    drop_question("the person asked about ", " left");
  // What of theirs waits for more evidence: none can come now. A hand gesture alone would be
  // confirmed ("Do you want me to turn right?" to an empty room), so it goes; their words are
  // decided now, as a command of theirs, but they are asked nothing (prompt()).
  if (s_.waiting && s_.waiting->person == departed_) {
    Waiting w = std::move(*s_.waiting);
    s_.waiting.reset();
    if (!w.words.empty()) decide(evidence_from(w));
  }
}

void DialogueImpl::drop_question(const std::string& before, const std::string& after) {
  const std::vector<std::int64_t> causes = s_.pending.causes;  // emit() adds this event
  const std::string awaited = s_.pending.awaiting.empty() ? "the command" : s_.pending.awaiting;
  s_.pending = Pending{};
  emit(kRobotStatus,
       RobotStatus{running() ? "working" : "waiting", s_.running.id, s_.holding,
                   before + awaited + after + "; " +
                       (running() ? "working on the task" : "waiting for a command")},
       causes);
}

void DialogueImpl::check_deadlines() {
  if (auto t = command_deadline(s_, o_); t && s_.now >= *t) {
    // Not accepted, or not done, in time: failed, and the person is told.
    const bool accepted = s_.running.status != "issued";
    const double bound = accepted ? o_.done_timeout_s : o_.accept_timeout_s;
    CommandReport r;
    r.command_id = s_.running.id;
    char text[96];
    std::snprintf(text, sizeof text, "timed out: not %s within %g s",
                  accepted ? "done" : "accepted", bound);
    r.message = text;
    emit(kCommandFailed, r, {e_.seq});
    s_.running.status.clear();
    status("failed",
           accepted ? "the task took too long; I stopped trying"
                    : "the navigation did not take the task; I could not do it",
           true);
  }
  if (s_.waiting && s_.now >= s_.waiting->deadline) {
    Waiting w = std::move(*s_.waiting);
    s_.waiting.reset();
    decide(evidence_from(w));
  }
  if (s_.pending.active() && s_.pending.deadline > 0 && s_.now >= s_.pending.deadline &&
      !s_.waiting) {
    const std::vector<std::int64_t> causes = s_.pending.causes;
    const std::string awaited = s_.pending.awaiting;
    s_.pending = Pending{};
    emit(kRobotStatus,
         RobotStatus{"waiting", s_.running.id, s_.holding,
                     "no answer to the question about " + awaited + "; waiting for a command"},
         causes);
  }
}

std::set<std::string> DialogueImpl::keywords() const {
  std::set<std::string> k = default_keywords();
  const auto t = table_.words();
  k.insert(t.begin(), t.end());
  for (const auto& [id, o] : s_.world.objects()) {
    if (!o.type.empty()) {
      k.insert(o.type);
      k.insert(o.type + "s");
    }
    if (!o.colour.empty()) k.insert(o.colour);
  }
  for (const auto& [name, pl] : s_.world.places()) k.insert(name);
  return k;
}

static std::vector<SpokenWordEvent> words_of(const json& p, const char* key) {
  std::vector<SpokenWordEvent> w;
  if (!p.contains(key) || !p.at(key).is_array()) return w;  // absent, or erased
  for (const auto& x : p.at(key)) {
    if (!x.is_object()) continue;
    SpokenWordEvent s;
    s.text = normalize_word(x.value("text", ""));
    s.confidence = x.value("confidence", 0.0);
    s.start = x.value("start", Micros{0});
    s.end = x.value("end", Micros{0});
    if (!s.text.empty()) w.push_back(s);
  }
  return w;
}

void DialogueImpl::on_utterance() {
  const json& p = e_.payload;
  if (!p.is_object()) return;
  Waiting w;
  w.seqs = {e_.seq};
  w.words = words_of(p, "words");
  w.rejected = words_of(p, "rejected");
  w.person = p.value("person_id", "");
  w.user = user_of(w.person, event_user_id(e_));
  w.start = p.value("start", e_.occurred_at);
  w.end = p.value("end", e_.occurred_at);

  // Stop wins from any word at any confidence, heard or rejected (6.2.4).
  if (const ActionDef* st = table_.stop_action()) {
    for (const auto* list : {&w.words, &w.rejected})
      for (const auto& word : *list)
        for (const auto& ph : st->phrases)
          if (ph.size() == 1 && ph[0] == word.text) {
            stop("speech", word.text, word.confidence);
            return;
          }
  }
  // Cancel: "cancel" or "never mind" among the heard words (not the rejected ones: unlike stop,
  // a misheard cancel would abandon a task the person wanted).
  for (size_t i = 0; i < w.words.size(); ++i) {
    const std::string& t = w.words[i].text;
    if (t == "cancel" ||
        (t == "never" && i + 1 < w.words.size() && w.words[i + 1].text == "mind")) {
      cancel("speech", t == "cancel" ? "cancel" : "never mind");
      return;
    }
  }
  // An utterance soon after one still waiting continues it ("pick up … that cup").
  if (s_.waiting && w.start - s_.waiting->end <= micros(o_.merge_s)) {
    Waiting& old = *s_.waiting;
    old.seqs.push_back(e_.seq);
    old.words.insert(old.words.end(), w.words.begin(), w.words.end());
    old.rejected.insert(old.rejected.end(), w.rejected.begin(), w.rejected.end());
    old.end = std::max(old.end, w.end);
    w = std::move(old);
    s_.waiting.reset();
  } else if (s_.waiting) {
    Waiting older = std::move(*s_.waiting);
    s_.waiting.reset();
    decide(evidence_from(older));
  }
  // Wait for late gestures when a word wants one.
  Interpretation in = s_.word_maps.interpret(w.user, w.words, keywords());
  Micros last_deictic = 0;
  const Scores actions = speech_action_prs(in.words, table_);
  const bool place_named = !speech_place_prs(in.words, s_.world).empty();
  for (const auto& iw : in.words) {
    bool wants = table_.is_object_deictic(iw.text) || table_.is_place_deictic(iw.text) ||
                 is_object_word(iw.text, s_.world);
    // An action word that needs an object or a place: a gesture may give it.
    for (const auto& [name, prs] : actions) {
      const ActionDef* a = table_.action(name);
      if (!a || a->stop) continue;
      for (const auto& ph : a->phrases)
        if (!ph.empty() && ph[0] == iw.text &&
            (a->needs_class(CommandClass::kObject) ||
             (a->needs_class(CommandClass::kPlace) && !place_named)))
          wants = true;
    }
    if (wants) last_deictic = std::max(last_deictic, std::max(iw.end, iw.start));
  }
  if (last_deictic > 0) {
    double lag = 0;
    if (auto it = s_.patterns.find(w.user); it != s_.patterns.end())
      lag = std::max(0.0, -it->second.lag_s);  // gestures after the word: wait that much longer
    w.deadline = std::max(last_deictic, w.end) + micros(o_.wait_s + lag);
    if (w.deadline > s_.now) {
      s_.waiting = std::move(w);
      return;
    }
  }
  decide(evidence_from(w));
}

// Where the speaker stands: their own face's last sighting; an utterance that names nobody (a
// recogniser that cannot tell who spoke) is the one person's seen in the last kSpeakerRecentS,
// none when several were; else the eye of their pointing in the evidence's window.
std::optional<Point3> DialogueImpl::speaker_at(const Evidence& ev) const {
  constexpr double kSpeakerRecentS = 10;
  if (!ev.person.empty())
    if (auto it = s_.seen_at.find(ev.person); it != s_.seen_at.end()) return it->second.first;
  if (ev.person.empty()) {
    const Micros since = s_.now - micros(kSpeakerRecentS);
    const std::pair<Point3, Micros>* only = nullptr;
    int n = 0;
    for (const auto& [person, at] : s_.seen_at)
      if (at.second >= since) only = &at, ++n;
    if (n == 1) return only->first;
  }
  for (auto it = s_.deictic.rbegin(); it != s_.deictic.rend(); ++it)
    if (it->type == kPointingVector && it->payload.value("person_id", "") == ev.person &&
        it->payload.contains("eye")) {
      const Point3 eye = it->payload.at("eye").get<Point3>();
      if (eye.x != 0 || eye.y != 0 || eye.z != 0) return eye;  // unset for some methods
    }
  return std::nullopt;
}

Evidence DialogueImpl::evidence_from(const Waiting& w) {
  Evidence ev;
  ev.person = w.person;
  ev.user = w.user;
  ev.start = w.start;
  ev.end = w.end;
  ev.causes = w.seqs;
  ev.trigger = w.words.empty() && !w.gesture.empty() ? w.gesture : kSpeechUtterance;
  ev.interpretation = s_.word_maps.interpret(w.user, w.words, keywords());
  ev.words = ev.interpretation.words;
  for (const auto& ig : ev.interpretation.ignored) ev.ignored.push_back(ig.text);
  return ev;
}

void DialogueImpl::on_hand_gesture() {
  const json& p = e_.payload;
  const std::string person = p.value("person_id", "");
  const std::string owner = p.value("owner", "");
  const std::string name = p.value("name", "");
  const std::string user = user_of(person, event_user_id(e_));
  // A person's own template or definition means something only for that person.
  if (!owner.empty() && owner != user) return;
  const GestureMeaning* meaning = table_.gesture(name);
  if (e_.type == kGesturePosture) {
    auto it = s_.last_posture.find(person);
    const bool repeat = it != s_.last_posture.end() && it->second.first == name &&
                        e_.occurred_at - it->second.second <= micros(o_.posture_repeat_s);
    s_.last_posture[person] = {name, e_.occurred_at};
    if (repeat) return;  // held: the same gesture again
  }
  const ActionDef* a =
      meaning && !meaning->action.empty() ? table_.action(meaning->action) : nullptr;
  // Stop wins at once (6.2.4), and only there: a stop gesture is not kept as evidence, or a stop
  // hand still raised when the next words come would make them an ordinary command "stop".
  if (a && a->stop) {
    double conf = 1;
    if (e_.type == kGestureMotion) conf = p.value("prs", 1.0);
    stop(e_.type == kGesturePosture ? "posture" : "motion", name, std::clamp(conf, 0.0, 1.0));
    return;
  }
  s_.hand.push_back({e_.seq, e_.type, e_.occurred_at, p});
  if (!meaning && e_.type == kGesturePosture && name == kCancelPosture) {
    cancel("posture", name, /*keep_waiting=*/true);
    return;
  }
  if (!meaning) return;
  if (s_.waiting) return;  // evidence for the utterance that is waiting
  if (!meaning->answer.empty()) {
    if (s_.pending.awaiting != "yes_no") return;
    Evidence ev;  // a thumbs up answers the confirmation at once
    ev.person = person;
    ev.user = user;
    ev.start = ev.end = e_.occurred_at;
    ev.causes = {e_.seq};
    ev.trigger = e_.type;
    decide(ev);
    return;
  }
  // A gesture meaning an action waits, in event time, for words that may come with it: people
  // raise a hand as they start to speak, and the utterance is reported only after it ends. Words
  // starting within merge_s of it join it; without words it is decided alone (and confirmed).
  Waiting w;
  w.seqs = {e_.seq};
  w.person = person;
  w.user = user;
  w.start = w.end = e_.occurred_at;
  w.deadline = e_.occurred_at + micros(o_.gesture_alone_wait_s);
  w.gesture = e_.type;
  s_.waiting = std::move(w);
}

void DialogueImpl::on_deictic_answer() {
  // A pointing gesture answers a question about an object or a place when no utterance waits; a
  // look answers one about an object, if it is at one of the objects asked about (within one
  // angular scale, 15°: a person looking back at the robot answers nothing).
  if (s_.waiting || !s_.pending.active()) return;
  if (s_.pending.awaiting != "object" && s_.pending.awaiting != "place") return;
  if (e_.occurred_at + micros(1.0) < s_.pending.asked_at) return;  // from before the question
  if (e_.type == kAttentionVector) {
    if (s_.pending.awaiting != "object") return;
    const SelectionResult sel =
        attention_prs(e_.payload.get<AttentionVector>(), s_.world, o_.selection);
    bool at_one = false;
    for (const auto& c : sel.all) {
      const bool asked = s_.pending.candidates.empty() ||
                         std::find(s_.pending.candidates.begin(), s_.pending.candidates.end(),
                                   c.object_id) != s_.pending.candidates.end();
      if (asked && !c.terms.empty() &&
          c.terms.front().angle_deg <= o_.selection.attention_scale_deg)
        at_one = true;
    }
    if (!at_one) return;
  }
  Evidence ev;
  ev.person = e_.payload.value("person_id", "");
  ev.user = user_of(ev.person, event_user_id(e_));
  ev.start = ev.end = e_.occurred_at;
  ev.causes = {e_.seq};
  ev.trigger = e_.type;
  ev.answer_only_gesture = true;
  decide(ev);
}

void DialogueImpl::on_lifecycle() {
  const json& p = e_.payload;
  const std::string id = p.is_object() ? p.value("command_id", "") : "";
  if (id.empty() || id != s_.running.id || !running()) return;
  if (e_.type == kCommandAccepted) {
    s_.running.status = "accepted";
    status("working", "working on the task", false);
  } else if (e_.type == kCommandProgress) {
    s_.running.status = "in_progress";
  } else if (e_.type == kCommandDone) {
    for (const auto& st : s_.running.steps) {
      if (st.op == "grasp") s_.holding = st.target;
      if (st.op == "release" || st.op == "place") s_.holding.clear();
    }
    s_.running.status.clear();
    status("finished", "task finished", true);
  } else if (e_.type == kCommandFailed) {
    s_.running.status.clear();
    status("failed", "task failed", true);
  } else if (e_.type == kCommandCancelled) {
    s_.running.status.clear();
    status("waiting", "task cancelled; waiting for a command", true);
  }
}

std::vector<std::vector<Buffered>> DialogueImpl::pointing_gestures(
    const std::string& person) const {
  // Vectors of one gesture (one per method) arrive together: group those close in time.
  std::vector<std::vector<Buffered>> g;
  for (const auto& b : s_.deictic) {
    if (b.type != kPointingVector) continue;
    const std::string who = b.payload.value("person_id", "");
    if (!person.empty() && !who.empty() && who != person) continue;
    bool joined = false;
    for (auto& grp : g) {
      const auto& f = grp.front();
      if (std::llabs(f.at - b.at) <= micros(o_.gesture_group_s) &&
          f.payload.value("method", "") != b.payload.value("method", "") &&
          f.payload.value("hand", "") == b.payload.value("hand", "") && grp.size() < 2) {
        grp.push_back(b);
        joined = true;
        break;
      }
    }
    if (!joined) g.push_back({b});
  }
  return g;
}

static GestureRef gesture_ref(const std::vector<Buffered>& g) {
  GestureRef r;
  r.seq = g.front().seq;
  Micros sum = 0;
  for (const auto& b : g) {
    r.quality = std::max(r.quality, b.payload.value("quality", 0.0));
    sum += b.at;
  }
  r.at = sum / Micros(g.size());
  return r;
}

FusionWeights DialogueImpl::weights_for(const std::string& user) const {
  auto it = s_.weights.find(user);
  return it == s_.weights.end() ? table_.weights() : it->second;
}

Decision DialogueImpl::fuse(const Evidence& ev, const Pending* answering) {
  Decision d;
  const FusionWeights w = weights_for(ev.user);
  const double margin = table_.tie_margin();
  AlignmentParams ap = o_.alignment;
  if (auto it = s_.patterns.find(ev.user); it != s_.patterns.end()) ap.lag_s = it->second.lag_s;

  // Hand gestures near the utterance (or the gesture that triggered this).
  Scores posture, motion;
  for (const auto& h : s_.hand) {
    if (std::llabs(h.at - ev.start) > micros(o_.gesture_window_s) &&
        std::llabs(h.at - ev.end) > micros(o_.gesture_window_s))
      continue;
    const std::string who = h.payload.value("person_id", "");
    if (!ev.person.empty() && !who.empty() && who != ev.person) continue;
    if (h.type == kGesturePosture) {
      auto gp = h.payload.get<GesturePosture>();
      Scores sc = gp.scores.empty() ? Scores{{gp.name, 1.0}} : posture_prs(gp.scores);
      // Only the recognised posture speaks; the rest of its list is how close others came.
      for (const auto& [k, v] : sc)
        if (k == gp.name) posture[k] = std::max(posture[k], v);
    } else {
      auto gm = h.payload.get<GestureMotion>();
      Scores sc = motion_prs(gm.candidates);
      if (sc.empty()) sc[gm.name] = gm.prs;
      for (const auto& [k, v] : sc)
        if (k == gm.name) motion[k] = std::max(motion[k], v);
    }
  }
  for (const auto& word : ev.words) {
    d.yes = d.yes || table_.is_yes(word.text);
    d.no = d.no || table_.is_no(word.text);
  }
  for (const auto& [name, v] : posture)
    if (const GestureMeaning* m = table_.gesture(name); m && m->answer == "yes") d.yes = true;

  // Action.
  d.action = combine({{"speech", w.speech, speech_action_prs(ev.words, table_)},
                      {"posture", w.posture, gesture_actions(posture, table_)},
                      {"motion", w.motion, gesture_actions(motion, table_)}},
                     margin);
  // Direction.
  d.direction = combine({{"speech", w.speech, speech_direction_prs(ev.words, table_)},
                         {"posture", w.posture, gesture_directions(posture, table_)}},
                        margin);

  // Object: speech 6.4, the pointing gesture aligned with the object keywords (6.3, 5.6), the
  // attention aligned with the demonstrative or, without one, with the pointing (6.2).
  std::vector<Micros> object_anchors, demonstratives, place_anchors;
  for (const auto& word : ev.words) {
    if (table_.is_object_deictic(word.text)) demonstratives.push_back(word.start);
    if (table_.is_object_deictic(word.text) || is_object_word(word.text, s_.world))
      object_anchors.push_back(word.start);
    if (table_.is_place_deictic(word.text)) place_anchors.push_back(word.start);
  }
  // A spoken action that needs an object or a place, with no word naming one (a missed "that"
  // or "cup"): a pointing gesture near any of the keywords may still give it, so the keywords
  // anchor the gesture (beyond the thesis, whose alignment needs the deictic word itself).
  std::vector<std::string> action_hints;
  if (d.action.decided) action_hints.push_back(d.action.value);
  if (d.action.ambiguous()) action_hints = d.action.tied;
  if (answering && !answering->action.empty()) action_hints.push_back(answering->action);
  bool wants_object = false, wants_place = false;
  for (const auto& name : action_hints)
    if (const ActionDef* a = table_.action(name)) {
      wants_object = wants_object || a->needs_class(CommandClass::kObject);
      wants_place = wants_place || a->needs_class(CommandClass::kPlace);
    }
  if (wants_object && object_anchors.empty())
    for (const auto& word : ev.words) object_anchors.push_back(word.start);
  if (wants_place && place_anchors.empty() && speech_place_prs(ev.words, s_.world).empty())
    for (const auto& word : ev.words) place_anchors.push_back(word.start);
  const std::optional<Point3> speaker = speaker_at(ev);
  const Scores speech_objects =
      speech_object_prs(ev.words, s_.world, table_, speaker ? &*speaker : nullptr);
  d.object_mentioned = !speech_objects.empty() || !demonstratives.empty();
  d.place_mentioned = !place_anchors.empty();

  const auto gestures = pointing_gestures(ev.person);
  std::vector<GestureRef> refs;
  for (const auto& g : gestures) refs.push_back(gesture_ref(g));
  auto best_for = [&](const std::vector<Micros>& anchors, const char* word_kind) {
    int best = -1;
    double best_p = 0;
    for (Micros a : anchors) {
      Coupling c = couple(refs, a, ap);
      for (size_t i = 0; i < refs.size(); ++i) {
        if (c.all[i] <= 0) continue;
        d.alignment.push_back({{"word", word_kind},
                               {"word_at", a},
                               {"kind", "pointing"},
                               {"seq", refs[i].seq},
                               {"prs", c.all[i]},
                               {"dt_ms", (a - refs[i].at) / 1000},
                               {"quality", refs[i].quality},
                               {"chosen", int(i) == c.index}});
      }
      if (c.index >= 0 && c.prs > best_p) {
        best_p = c.prs;
        best = c.index;
      }
    }
    return best;
  };
  int obj_g = best_for(object_anchors, "object");
  int place_g = best_for(place_anchors, "place");
  if (obj_g >= 0) d.object_mentioned = true;
  if (place_g >= 0) d.place_mentioned = true;
  if (ev.answer_only_gesture) {
    // The pointing that answers the question is the event itself.
    for (size_t i = 0; i < refs.size(); ++i)
      for (const auto& b : gestures[i])
        if (b.seq == e_.seq) {
          if (answering && answering->awaiting == "object") obj_g = int(i);
          if (answering && answering->awaiting == "place") place_g = int(i);
        }
    d.object_mentioned = d.object_mentioned || obj_g >= 0;
    d.place_mentioned = d.place_mentioned || place_g >= 0;
  }
  Scores pointing_objects;
  if (obj_g >= 0) {
    std::vector<PointingVector> vs;
    for (const auto& b : gestures[obj_g]) vs.push_back(b.payload.get<PointingVector>());
    d.object_gesture = gestures[obj_g];
    Point3 person_at = vs.front().eye;
    const PreferenceCounts& prefs = s_.prefs.counts_for(ev.user);
    SelectionResult sel = pointing_prs(vs, s_.world, person_at, prefs, o_.selection);
    for (const auto& c : sel.all)
      if (c.prs > 0) pointing_objects[c.object_id] = c.prs;
  }
  // Attention: aligned with the demonstrative; without one, with the chosen pointing gesture;
  // without either, with the object words.
  std::vector<Micros> attention_anchors = demonstratives;
  if (attention_anchors.empty() && obj_g >= 0) attention_anchors.push_back(refs[obj_g].at);
  if (attention_anchors.empty()) attention_anchors = object_anchors;
  if (ev.answer_only_gesture && ev.trigger == kAttentionVector) {
    attention_anchors = {e_.occurred_at};  // the look that answers the question
    d.object_mentioned = true;
  }
  Scores attention_objects;
  if (d.object_mentioned && !attention_anchors.empty()) {
    std::vector<GestureRef> arefs;
    std::vector<const Buffered*> abuf;
    for (const auto& b : s_.deictic) {
      if (b.type != kAttentionVector) continue;
      const std::string who = b.payload.value("person_id", "");
      if (!ev.person.empty() && !who.empty() && who != ev.person) continue;
      arefs.push_back({b.seq, b.at, b.payload.value("quality", 0.0)});
      abuf.push_back(&b);
    }
    int best = -1;
    double best_p = 0;
    for (Micros a : attention_anchors) {
      Coupling c = couple(arefs, a, ap);
      if (c.index >= 0 && c.prs > best_p) {
        best_p = c.prs;
        best = c.index;
      }
    }
    if (best >= 0) {
      d.alignment.push_back({{"word", demonstratives.empty() ? "pointing" : "object"},
                             {"word_at", attention_anchors.front()},
                             {"kind", "attention"},
                             {"seq", arefs[best].seq},
                             {"prs", best_p},
                             {"dt_ms", (attention_anchors.front() - arefs[best].at) / 1000},
                             {"quality", arefs[best].quality},
                             {"chosen", true}});
      SelectionResult sel =
          attention_prs(abuf[best]->payload.get<AttentionVector>(), s_.world, o_.selection);
      for (const auto& c : sel.all)
        if (c.prs > 0) attention_objects[c.object_id] = c.prs;
    }
  }
  std::vector<std::string> restrict;
  if (answering && answering->awaiting == "object") restrict = answering->candidates;
  if (d.object_mentioned || !restrict.empty())
    d.object = combine({{"speech", w.speech, speech_objects},
                        {"pointing", w.pointing, pointing_objects},
                        {"attention", w.gaze, attention_objects}},
                       margin, restrict);

  // Place: a named place by speech, or the floor spot of the pointing aligned with here/there.
  Scores speech_places = speech_place_prs(ev.words, s_.world);
  d.place_mentioned = d.place_mentioned || !speech_places.empty();
  Scores pointing_places;
  if (place_g >= 0) {
    // The floor spot: the methods' spots averaged with 5.7's weights p(m) (method_weight: the
    // floor is low; the distance is the spot's from the hand), as the object selection weighs
    // them, rather than whichever vector came last. Equal weights when none has one.
    const PreferenceCounts& prefs = s_.prefs.counts_for(ev.user);
    std::vector<std::pair<double, FloorSpot>> spots;
    double sw = 0;
    for (const auto& b : gestures[place_g]) {
      auto v = b.payload.get<PointingVector>();
      if (!v.floor) continue;
      const double reach = std::hypot(v.floor->x - v.origin.x, v.floor->y - v.origin.y);
      const double w =
          method_weight(v, prefs, HeightLevel::kLow, distance_level(reach)).value_or(0);
      spots.emplace_back(w, *v.floor);
      sw += w;
      pointing_places["spot"] = std::max(pointing_places["spot"], v.quality);
    }
    if (!spots.empty()) {
      double sx = 0, sy = 0;
      for (const auto& [w, f] : spots) {
        const double share = sw > 0 ? w / sw : 1.0 / spots.size();
        sx += share * f.x;
        sy += share * f.y;
      }
      d.spot = {"spot", "", sx, sy, 0};
    }
  }
  if (d.place_mentioned)
    d.place = combine(
        {{"speech", w.speech, speech_places}, {"pointing", w.pointing, pointing_places}}, margin);
  return d;
}

void DialogueImpl::decide(const Evidence& ev) {
  ++s_.decisions;
  const bool answering = s_.pending.active() && !s_.pending.awaiting.empty();
  Decision d = fuse(ev, answering ? &s_.pending : nullptr);
  std::vector<std::int64_t> causes = ev.causes;
  for (const auto& b : d.object_gesture) causes.push_back(b.seq);

  // A yes or no answers a confirmation, unless an action was spoken with it ("no, turn left"):
  // a hand gesture meaning an action in the answer's window does not make it a new command (a
  // hand read as turn_left while the person says yes would otherwise turn the robot instead of
  // doing what was confirmed; the full-mode eval saw it).
  const bool spoken_action =
      d.action.decided && d.action.candidates.front().modes.count("speech") > 0;
  if (answering && s_.pending.awaiting == "yes_no" && (d.yes || d.no) && !spoken_action) {
    s_.pending.causes.insert(s_.pending.causes.end(), causes.begin(), causes.end());
    if (d.yes && !d.no) {
      result(d, ev, "yes", "confirmed: issue", "the person confirmed: issuing the command");
      issue(true);
    } else {
      const std::string turn = s_.pending.turn;
      result(d, ev, "no", "declined: ask again", "the person said no: asking again");
      s_.pending = Pending{};
      s_.pending.turn = turn;
      s_.pending.person = ev.person;
      s_.pending.user = ev.user;
      s_.pending.causes = causes;
      prompt("ask_missing", "action", "action", {}, "What do you want me to do?",
             "the confirmation was declined");
    }
    return;
  }
  const bool new_command = d.action.decided && (!answering || s_.pending.action.empty() ||
                                                d.action.value != s_.pending.action);
  // Nor does a hand gesture without a spoken action replace a confirmation the person has not
  // answered yet (stop has already won above): resting hands misread as come_here or turn_left
  // while the person was about to say yes replaced the question, and the yes then confirmed the
  // misreading. To ask for something else, the person says no first or speaks the new command:
  // while a yes or no is awaited, only a spoken action makes a new command.
  if (new_command && answering && s_.pending.awaiting == "yes_no" && !spoken_action) {
    result(d, ev, "ignored", "gesture while a confirmation is pending",
           "a hand gesture meaning " + d.action.value +
               " came while the robot waited for a yes or no: the question stands");
    return;
  }
  if (!answering || new_command) {
    s_.pending = Pending{};
    s_.pending.turn = "turn-" + std::to_string(ev.causes.empty() ? e_.seq : ev.causes.front());
    s_.pending.person = ev.person;
    s_.pending.user = ev.user;
  }
  s_.pending.causes.insert(s_.pending.causes.end(), causes.begin(), causes.end());
  advance(d, ev, answering && !new_command ? "answer" : "new");
}

void DialogueImpl::advance(Decision& d, const Evidence& ev, const std::string& rule_in) {
  Pending& pd = s_.pending;
  std::vector<std::string> missing, ambiguous;
  // Fill the classes this decision settled.
  if (d.action.decided && pd.action.empty()) {
    pd.action = d.action.value;
    const auto& c = d.action.candidates.front().modes;
    pd.how = c.count("speech") ? "spoken" : c.count("posture") ? "posture" : "motion";
  }
  // put down / put down at, and the like: tied actions resolved by what the person gave.
  if (!d.action.decided && d.action.ambiguous() && pd.action.empty()) {
    const ActionDef* best = nullptr;
    int best_score = -1;
    for (const auto& name : d.action.tied) {
      const ActionDef* a = table_.action(name);
      if (!a) continue;
      int score = 0;
      bool complete = true;
      for (CommandClass c : a->needs) {
        const bool have =
            (c == CommandClass::kObject && (d.object.decided || d.object.ambiguous())) ||
            (c == CommandClass::kPlace && (d.place.decided || d.place.ambiguous())) ||
            (c == CommandClass::kDirection && d.direction.decided);
        complete = complete && have;
        score += have ? 2 : 0;
      }
      if (complete) score += 10;
      if (a->when_holding && s_.holding.empty()) score -= 5;
      if (score > best_score) {
        best_score = score;
        best = a;
      }
    }
    if (best) {
      pd.action = best->name;
      pd.how = "spoken";
    }
  }
  if (d.object.decided) pd.object = d.object.value;
  if (d.direction.decided) pd.direction = d.direction.value;
  if (d.place.decided) {
    if (d.place.value == "spot") {
      pd.place = d.spot;
    } else if (const WorldPlace* wp = s_.world.place(d.place.value)) {
      pd.place = {"place", wp->name, wp->x, wp->y, wp->yaw_deg};
    }
  }
  if (d.object.decided && !d.object_gesture.empty()) pd.gesture = d.object_gesture;

  // No action: infer one from the classes given and the robot's state (6.2.5).
  bool inferred = false;
  if (pd.action.empty()) {
    std::set<CommandClass> given;
    if (!pd.object.empty() || d.object.ambiguous()) given.insert(CommandClass::kObject);
    if (!pd.place.kind.empty() || d.place.ambiguous()) given.insert(CommandClass::kPlace);
    // "left" or "right" with an object is the side it stands on (speech_object_prs), not a
    // direction to turn: "... the cup on the left" with its verb lost is still an object request.
    if (!pd.direction.empty() &&
        !(is_side_word(pd.direction) && given.count(CommandClass::kObject)))
      given.insert(CommandClass::kDirection);
    std::vector<const ActionDef*> fits;
    for (const auto& a : table_.actions()) {
      if (a.stop || a.needs.empty()) continue;
      std::set<CommandClass> needs(a.needs.begin(), a.needs.end());
      if (needs == given) fits.push_back(&a);
    }
    const ActionDef* chosen = nullptr;
    std::string how = "inferred";
    // Holding one of several objects that tie ("the cup"): the one in the hand is meant.
    if (pd.object.empty() && d.object.ambiguous() && !s_.holding.empty() &&
        std::find(d.object.tied.begin(), d.object.tied.end(), s_.holding) != d.object.tied.end())
      pd.object = s_.holding;
    if (!pd.object.empty() && pd.object == s_.holding) {
      for (const auto* a : fits)
        if (a->when_holding) chosen = a, how = "robot_state";
    } else {
      fits.erase(std::remove_if(fits.begin(), fits.end(),
                                [](const ActionDef* a) { return a->when_holding; }),
                 fits.end());
      if (fits.size() == 1) chosen = fits.front();
      // Several fit: what this person asked for most often (at least twice), else the table's
      // preference.
      if (!chosen && fits.size() > 1) {
        std::int64_t best = 1;
        if (auto h = s_.history.find(pd.user); h != s_.history.end())
          for (const auto* a : fits)
            if (auto c = h->second.find(a->name); c != h->second.end() && c->second > best) {
              best = c->second;
              chosen = a;
              how = "history";
            }
        for (size_t i = 0; !chosen && i < table_.infer_prefer().size(); ++i)
          for (const auto* a : fits)
            if (a->name == table_.infer_prefer()[i]) {
              chosen = a;
              how = "preferred";
            }
      }
    }
    if (chosen) {
      pd.action = chosen->name;
      pd.how = how;
      inferred = true;
    } else if (!given.empty() || rule_in == "answer") {
      std::string what = pd.object.empty() ? "" : " with " + describe_object(pd.object);
      if (d.object.ambiguous() && pd.object.empty()) what = "";
      result(d, ev, "ask_missing", "no action: several fit, ask",
             "no action was recognised and " + std::to_string(fits.size()) +
                 " actions fit what was given: asking what to do");
      prompt("ask_missing", "action", "action", {}, "What do you want me to do" + what + "?",
             "no action recognised");
      return;
    } else {
      result(d, ev, "ignored", "nothing understood",
             ev.words.empty() ? "no keyword and no gesture meaning a command"
                              : "no action and no class recognised in the keywords");
      if (rule_in != "answer") s_.pending = Pending{};
      return;
    }
  }

  const ActionDef* a = table_.action(pd.action);
  if (!a) {
    result(d, ev, "ignored", "unknown action", "action '" + pd.action + "' is not in the table");
    s_.pending = Pending{};
    return;
  }
  // Every class the action needs: decided, ambiguous (ask which) or missing (ask for it).
  for (CommandClass c : a->needs) {
    if (c == CommandClass::kObject && pd.object.empty()) {
      if (d.object.ambiguous()) {
        std::vector<std::string> tied = d.object.tied;
        std::string type;
        for (const auto& id : tied)
          if (const WorldObject* o = s_.world.object(id))
            type = type.empty() || type == o->type ? o->type : "object";
        if (type.empty()) type = "object";
        std::vector<std::string> named;
        for (const auto& id : tied) named.push_back(id);
        result(d, ev, "ask_which", "ambiguous object: ask which",
               "asked which " + type + ": " + join(named, " and ") + " tie at " +
                   fmt2(d.object.candidates.front().prs));
        std::string q = question_for(*a, c);
        prompt("ask_which", "object", "object", tied,
               "Which " + type + " do you want me to " + q + "?",
               join(named, " and ") + " tie at " + fmt2(d.object.candidates.front().prs));
      } else {
        result(d, ev, "ask_missing", "missing object: ask", "no object recognised for " + a->name);
        prompt("ask_missing", "object", "object", {},
               "What do you want me to " + question_for(*a, c) + "?", "the object is missing");
      }
      return;
    }
    if (c == CommandClass::kPlace && pd.place.kind.empty()) {
      const bool amb = d.place.ambiguous();
      result(d, ev, amb ? "ask_which" : "ask_missing",
             amb ? "ambiguous place: ask which" : "missing place: ask",
             amb ? "asked which place: " + join(d.place.tied, " and ") + " tie"
                 : "no place recognised for " + a->name);
      prompt(amb ? "ask_which" : "ask_missing", "place", "place",
             amb ? d.place.tied : std::vector<std::string>{},
             "Where do you want me to " + question_for(*a, c) + "?",
             amb ? "places tie" : "the place is missing");
      return;
    }
    if (c == CommandClass::kDirection && pd.direction.empty()) {
      result(d, ev, "ask_missing", "missing direction: ask", "no direction recognised");
      prompt("ask_missing", "direction", "direction", {},
             "Which way do you want me to " + question_for(*a, c) + "?",
             "the direction is missing");
      return;
    }
  }
  // Complete.
  if (running()) {
    result(d, ev, "busy", "one command at a time",
           "complete, but " + s_.running.id + " is still running");
    say("I am still working on the task.", "status", pd.causes);
    s_.pending = Pending{};
    return;
  }
  // Recognisers err: a command only a hand gesture gave is confirmed too (6.2.5 "the robot's
  // interpretation is incorrect"); stop never waits for anything.
  const bool gesture_only = (pd.how == "posture" || pd.how == "motion") && ev.words.empty();
  if (inferred || gesture_only || table_.must_confirm(*a)) {
    const std::string why = inferred       ? "the action was inferred (" + pd.how + ")"
                            : gesture_only ? "only a hand gesture gave the command"
                                           : "the action is confirmed before it runs";
    result(d, ev, "confirm", inferred ? "complete, action inferred: confirm" : "complete: confirm",
           "understood '" + command_text(*a) + "': " + why);
    prompt("confirm", "yes_no", "", {}, "Do you want me to " + command_text(*a) + "?", why);
    return;
  }
  result(d, ev, "issue", "complete: issue", "understood '" + command_text(*a) + "': issuing it");
  issue(false);
}

// ---- Outputs ----------------------------------------------------------------------------------

void DialogueImpl::emit(const std::string& type, json payload, std::vector<std::int64_t> causes,
                        const std::string& user) {
  Event d;
  d.type = type;
  d.payload = std::move(payload);
  if (!user.empty()) d.user_id = user;
  std::sort(causes.begin(), causes.end());
  causes.erase(std::unique(causes.begin(), causes.end()), causes.end());
  if (std::find(causes.begin(), causes.end(), e_.seq) == causes.end() && e_.seq > 0)
    causes.push_back(e_.seq);
  d.caused_by = causes;
  d.occurred_at = e_.occurred_at;
  out_->push_back(std::move(d));
}

void DialogueImpl::say(const std::string& text, const std::string& kind,
                       const std::vector<std::int64_t>& c, const std::string& user) {
  emit(kRobotSay, RobotSay{text, kind, "", 0}, c, user);
}

void DialogueImpl::prompt(const std::string& kind, const std::string& awaits,
                          const std::string& cls, const std::vector<std::string>& candidates,
                          const std::string& text, const std::string& reason) {
  Pending& pd = s_.pending;
  pd.awaiting = awaits;
  if (!departed_.empty() && pd.person == departed_)
    return drop_question("the person left before I could ask about ", "");
  pd.candidates = candidates;
  pd.asked_at = e_.occurred_at;
  pd.deadline = e_.occurred_at + micros(o_.answer_timeout_s);
  json pending = {{"action", pd.action},
                  {"object", pd.object},
                  {"place", pd.place},
                  {"direction", pd.direction}};
  emit(kDialoguePrompt,
       {{"turn", pd.turn},
        {"kind", kind},
        {"awaits", awaits},
        {"action", pd.action},
        {"class", cls},
        {"candidates", candidates},
        {"text", text},
        {"reason", reason},
        {"pending", pending}},
       pd.causes, pd.user);
  say(text, kind == "confirm" ? "confirmation" : "question", pd.causes, pd.user);
  emit(kRobotStatus, RobotStatus{"asking", s_.running.id, s_.holding, text}, pd.causes);
}

void DialogueImpl::status(const std::string& state, const std::string& text, bool speak) {
  emit(kRobotStatus, RobotStatus{state, s_.running.id, s_.holding, text});
  if (speak) {
    std::string t = text;
    if (!t.empty()) t[0] = char(std::toupper(static_cast<unsigned char>(t[0])));
    say(t + ".", "status", {});
  }
}

void DialogueImpl::stop(const std::string& mode, const std::string& trigger, double confidence) {
  CommandStop st;
  st.command_id = "stop-" + std::to_string(e_.seq);
  if (running()) st.stops.push_back(s_.running.id);
  st.mode = mode;
  st.trigger = trigger;
  st.confidence = std::clamp(confidence, 0.0, 1.0);
  emit(kCommandStop, st, {e_.seq});
  s_.running.status.clear();
  s_.waiting.reset();
  s_.pending = Pending{};
  emit(kRobotStatus, RobotStatus{"stopped", st.command_id, s_.holding, "stopped"}, {e_.seq});
  say("Stopping.", "status", {e_.seq});
}

void DialogueImpl::cancel(const std::string& mode, const std::string& trigger, bool keep_waiting) {
  if (!keep_waiting) s_.waiting.reset();
  if (!running()) {
    if (s_.pending.active()) {
      s_.pending = Pending{};
      emit(kRobotStatus, RobotStatus{"waiting", "", s_.holding, "waiting for a command"}, {e_.seq});
      say("Okay, never mind.", "status", {e_.seq});
    }
    return;
  }
  CommandReport r;
  r.command_id = s_.running.id;
  r.message = "cancelled (" + mode + ": " + trigger + ")";
  emit(kCommandCancelled, r, {e_.seq});
  s_.running.status.clear();
  s_.pending = Pending{};
  emit(kRobotStatus,
       RobotStatus{"waiting", r.command_id, s_.holding, "task cancelled; waiting for a command"},
       {e_.seq});
  say("Cancelled.", "status", {e_.seq});
}

void DialogueImpl::issue(bool confirmed) {
  Pending& pd = s_.pending;
  const ActionDef* a = table_.action(pd.action);
  if (!a) return;
  CommandIssued c;
  c.command_id = "cmd-" + std::to_string(e_.seq);
  c.action = a->name;
  c.turn = pd.turn;
  c.confirmed = confirmed;
  c.text = command_text(*a);
  for (CommandClass k : a->needs) {
    CommandTarget t;
    t.kind = std::string(to_string(k));
    if (k == CommandClass::kObject) {
      t.id = pd.object;
      if (const WorldObject* o = s_.world.object(pd.object)) {
        t.x = o->position.x;
        t.y = o->position.y;
        t.z = o->position.z;
      }
    } else if (k == CommandClass::kPlace) {
      t.kind = pd.place.kind == "spot" ? "spot" : "place";
      t.id = pd.place.name;
      t.x = pd.place.x;
      t.y = pd.place.y;
      t.yaw_deg = pd.place.yaw_deg;
    } else {
      t.id = pd.direction;
    }
    c.targets.push_back(t);
  }
  for (const auto& st : a->steps) {
    std::string target = st.target;
    if (target == "object") target = pd.object;
    if (target == "place") target = pd.place.kind == "spot" ? "spot" : pd.place.name;
    if (target == "direction") target = pd.direction;
    c.steps.push_back({st.op, target});
  }
  emit(kCommandIssued, c, pd.causes, pd.user);
  // What a confirmed pointing selection teaches about the person's pointing (5.3-5.4).
  if (confirmed && !pd.user.empty() && !pd.gesture.empty() && !pd.object.empty()) {
    std::vector<PointingVector> vs;
    for (const auto& b : pd.gesture) vs.push_back(b.payload.get<PointingVector>());
    for (const auto& lp : learn_from_confirmation(vs, s_.world, vs.front().eye, pd.object))
      emit(kProfilePointing, lp, pd.causes, pd.user);
  }
  s_.running = Running{c.command_id, c.action, pd.object, "issued", c.steps, e_.occurred_at};
  ++s_.history[pd.user][c.action];
  emit(kRobotStatus, RobotStatus{"working", c.command_id, s_.holding, "working on the task"},
       pd.causes);
  s_.pending = Pending{};
}

void DialogueImpl::result(const Decision& d, const Evidence& ev, const std::string& outcome,
                          const std::string& rule, const std::string& summary) {
  json words = json::array();
  for (const auto& w : ev.words)
    words.push_back({{"text", w.text},
                     {"heard", w.mapped_from.empty() ? w.text : w.mapped_from},
                     {"confidence", w.confidence},
                     {"at", w.start},
                     {"map", w.map}});
  const Pending& pd = s_.pending;
  auto cls = [](const ClassDecision& c, bool needed) {
    json j = c.to_json();
    j["needed"] = needed;
    return j;
  };
  const ActionDef* a = table_.action(pd.action);
  json action = d.action.to_json();
  action["value"] = pd.action;
  action["how"] = pd.action.empty() ? "none" : pd.how;
  action["prs"] = d.action.candidates.empty() ? 0.0 : d.action.candidates.front().prs;
  json missing = json::array(), ambiguous = json::array();
  if (a)
    for (CommandClass c : a->needs) {
      const bool have = (c == CommandClass::kObject && !pd.object.empty()) ||
                        (c == CommandClass::kPlace && !pd.place.kind.empty()) ||
                        (c == CommandClass::kDirection && !pd.direction.empty());
      if (have) continue;
      const bool amb = (c == CommandClass::kObject && d.object.ambiguous()) ||
                       (c == CommandClass::kPlace && d.place.ambiguous());
      (amb ? ambiguous : missing).push_back(std::string(to_string(c)));
    }
  const FusionWeights w = weights_for(ev.user);
  json payload = {
      {"turn", pd.turn.empty() ? "turn-" + std::to_string(e_.seq) : pd.turn},
      {"trigger", ev.trigger},
      {"person_id", ev.person},
      {"words", words},
      {"ignored", ev.ignored},
      {"action", action},
      {"classes",
       {{"object", cls(d.object, a && a->needs_class(CommandClass::kObject))},
        {"place", cls(d.place, a && a->needs_class(CommandClass::kPlace))},
        {"direction", cls(d.direction, a && a->needs_class(CommandClass::kDirection))}}},
      {"alignment", d.alignment},
      {"weights",
       {{"speech", w.speech},
        {"pointing", w.pointing},
        {"gaze", w.gaze},
        {"posture", w.posture},
        {"motion", w.motion}}},
      {"missing", missing},
      {"ambiguous", ambiguous},
      {"outcome", outcome},
      {"rule", rule},
      {"summary", summary},
      {"pending",
       {{"action", pd.action},
        {"object", pd.object},
        {"place", pd.place},
        {"direction", pd.direction}}}};
  std::vector<std::int64_t> causes = pd.causes;
  causes.insert(causes.end(), ev.causes.begin(), ev.causes.end());
  emit(kFusionResult, std::move(payload), causes, ev.user);
}

// ---- Words ------------------------------------------------------------------------------------

std::string DialogueImpl::describe_object(const std::string& id) const {
  const WorldObject* o = s_.world.object(id);
  if (!o) return id;
  std::string d = "the " + (o->colour.empty() ? "" : o->colour + " ") + o->type;
  bool twin = false;
  for (const auto& [oid, other] : s_.world.objects())
    twin = twin || (oid != id && other.type == o->type && other.colour == o->colour);
  if (twin) {
    size_t k = id.size();
    while (k > 0 && std::isdigit(static_cast<unsigned char>(id[k - 1]))) --k;
    d += k < id.size() ? " number " + id.substr(k) : " " + id;
  }
  return d;
}

std::string DialogueImpl::describe_place(const PlaceValue& p) const {
  if (p.kind == "spot") return "that spot";
  return "the " + p.name;
}

// The action's text with the pending command's classes filled in. `asked` (a class being asked
// for) and any class without a value are left out, a class without a value with the preposition
// before it ("put {object} down at {place}" asking for the object, no place yet: "put down").
static std::string fill_text(std::string t, const std::map<std::string, std::string>& values,
                             const std::string& asked) {
  for (const auto& [cls, value] : values) {
    const std::string key = "{" + cls + "}";
    for (size_t at = t.find(key); at != std::string::npos; at = t.find(key)) {
      if (!value.empty() && cls != asked) {
        t.replace(at, key.size(), value);
        continue;
      }
      size_t from = at;
      for (const char* prep : {"at ", "to ", "on ", "in ", "into "}) {
        const std::string pw = prep;
        if (cls != asked && from >= pw.size() && t.compare(from - pw.size(), pw.size(), pw) == 0 &&
            (from == pw.size() || t[from - pw.size() - 1] == ' ')) {
          from -= pw.size();
          break;
        }
      }
      t.erase(from, at + key.size() - from);
    }
  }
  while (t.find("  ") != std::string::npos) t.erase(t.find("  "), 1);
  while (!t.empty() && t.back() == ' ') t.pop_back();
  while (!t.empty() && t.front() == ' ') t.erase(0, 1);
  return t;
}

std::string DialogueImpl::command_text(const ActionDef& a) const {
  return question_for(a, CommandClass::kObject, /*asking=*/false);
}

std::string DialogueImpl::question_for(const ActionDef& a, CommandClass c, bool asking) const {
  // "pick up {object}" asked for its object: "pick up"; "go to {place}": "go to".
  const Pending& pd = s_.pending;
  return fill_text(a.text,
                   {{"object", pd.object.empty() ? "" : describe_object(pd.object)},
                    {"place", pd.place.kind.empty() ? "" : describe_place(pd.place)},
                    {"direction", pd.direction}},
                   asking ? std::string(to_string(c)) : "");
}

// ---- Snapshot ---------------------------------------------------------------------------------

nlohmann::json Dialogue::snapshot() const {
  json j = {{"world", s_->world.to_json()},
            {"prefs", s_->prefs.to_json()},
            {"word_maps", s_->word_maps.snapshot()},
            {"person_user", s_->person_user},
            {"seen_at", s_->seen_at},
            {"deictic", s_->deictic},
            {"hand", s_->hand},
            {"pending", s_->pending},
            {"running", s_->running},
            {"holding", s_->holding},
            {"history", s_->history},
            {"now", s_->now},
            {"decisions", s_->decisions}};
  json patterns = json::object();
  for (const auto& [u, p] : s_->patterns)
    patterns[u] = {{"pattern", p.pattern}, {"lag_s", p.lag_s}};
  j["patterns"] = patterns;
  json weights = json::object();
  for (const auto& [u, w] : s_->weights)
    weights[u] = {{"speech", w.speech},
                  {"pointing", w.pointing},
                  {"gaze", w.gaze},
                  {"posture", w.posture},
                  {"motion", w.motion}};
  j["weights"] = weights;
  json last = json::object();
  for (const auto& [person, v] : s_->last_posture) last[person] = {v.first, v.second};
  j["last_posture"] = last;
  j["waiting"] = s_->waiting ? json(*s_->waiting) : json(nullptr);
  return j;
}

Status Dialogue::restore(const nlohmann::json& j) {
  try {
    auto s = std::make_unique<State>();
    if (Status st = s->world.from_json(j.at("world")); !st.ok()) return st;
    if (Status st = s->prefs.from_json(j.at("prefs")); !st.ok()) return st;
    if (Status st = s->word_maps.restore(j.at("word_maps")); !st.ok()) return st;
    s->person_user = j.at("person_user").get<std::map<std::string, std::string>>();
    if (j.contains("seen_at"))  // snapshots before the speaker's viewpoint have none
      s->seen_at = j["seen_at"].get<decltype(s->seen_at)>();
    s->deictic = j.at("deictic").get<std::vector<Buffered>>();
    s->hand = j.at("hand").get<std::vector<Buffered>>();
    s->pending = j.at("pending").get<Pending>();
    s->running = j.at("running").get<Running>();
    s->holding = j.at("holding").get<std::string>();
    s->history = j.at("history").get<std::map<std::string, std::map<std::string, std::int64_t>>>();
    s->now = j.at("now").get<Micros>();
    s->decisions = j.at("decisions").get<std::int64_t>();
    for (auto it = j.at("patterns").begin(); it != j.at("patterns").end(); ++it)
      s->patterns[it.key()] = {it->at("pattern").get<std::string>(), it->at("lag_s").get<double>()};
    if (j.contains("weights"))  // snapshots before per-person weights have none
      for (auto it = j["weights"].begin(); it != j["weights"].end(); ++it)
        s->weights[it.key()] = {it->at("speech").get<double>(), it->at("pointing").get<double>(),
                                it->at("gaze").get<double>(), it->at("posture").get<double>(),
                                it->at("motion").get<double>()};
    for (auto it = j.at("last_posture").begin(); it != j.at("last_posture").end(); ++it)
      s->last_posture[it.key()] = {it->at(0).get<std::string>(), it->at(1).get<Micros>()};
    if (!j.at("waiting").is_null()) s->waiting = j.at("waiting").get<Waiting>();
    s_ = std::move(s);
    return Status::Ok();
  } catch (const std::exception& e) {
    return Status::Corruption(std::string("dialogue snapshot: ") + e.what());
  }
}

}  // namespace hri
