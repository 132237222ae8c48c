// People and their profiles (thesis 3.3, 1.3.3): the projection "people", which folds every
// person's facets in log order and serves them as one profile (GET /api/v1/users/{id}):
//   user.enrolled      id, name, height, consent (who agreed, when, what may be kept)
//   profile.person     hand-set fields: name, height, fusion weights, voice, caregivers' notes
//   profile.face       face templates (and whether an image was kept) for identification
//   profile.postures / profile.gestures / profile.word_map / profile.pointing / profile.alignment
//                      the facets the Hands, Speech, Pointing and Dialogue issues learn
//   command.issued     how often the person asks for which objects and actions
//   user.identified    who is in view now, and how that was decided
//   user.erased        drops everything about the person; only the pseudonymous id and the time
//                      of erasure stay (so an auditor sees that someone was erased, not who)
//
// It is also the identity dialogue (thesis 3.3: "when still unsure, the robot asks"): when
// perception reports a person as ambiguous between close candidates, it asks "Are you Anna?"
// (dialogue.prompt confirm_identity + robot.say, both with the envelope's user_id = the named
// person, so erasing her erases the sentence), and the yes/no answer settles it: user.identified
// method confirmed, or status denied and the next candidate, then unknown with an offer to learn
// the person. Learning by dialogue: "learn my face" → consent question → "What is your name?" →
// user.enrolled (source dialogue) and user.identified method enrolled, on which the server
// captures face crops of the person (profile.face, source live). Answers wait in event time
// (wake_at), so replay asks and decides the same. A known person coming into view is greeted by
// name ("Hello, Anna."), and a stranger is offered to be learned ("Hello. I do not know you yet.
// May I learn your name and face ...?"), once per stay.
//
// Personal fields (names, notes, templates) live in this state; the log seals them at rest, and
// its checkpoints too (storage/README.md "Personal data").
//
// Thread: one thread applies; const methods may be called by that thread or under the host's lock.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "fusion/hand_profiles.h"
#include "fusion/selection.h"
#include "fusion/word_map.h"
#include "storage/events/people_events.h"
#include "storage/events/reducer.h"

namespace hri {

struct FaceRecord {
  std::string template_text;  // the recogniser's encoded template (perception/identity)
  int template_version = 1;
  std::string source;  // upload | live | dialogue
  double quality = 0;
  bool image_kept = false;  // the event carried the crop itself (sealed with a per-day key)
  std::int64_t seq = 0;
  Micros at = 0;
};

struct Person {
  std::string user_id;
  std::string name;  // "" when erased or never given
  double height_m = 0;
  Consent consent;
  std::string enrolled_via;  // api | dialogue
  std::int64_t enrolled_seq = 0;
  Micros enrolled_at = 0;
  std::map<std::string, FaceRecord> faces;  // face_id →
  nlohmann::json fusion_weights = nlohmann::json::object();
  std::string language;
  std::string notes;
  std::string alignment_pattern;  // "" none learned
  double lag_ms = 0;
  std::map<std::string, std::int64_t> asked_objects;  // object id → commands naming it
  std::map<std::string, std::int64_t> asked_actions;  // action → commands
  std::int64_t identifications = 0;
  Micros last_seen = 0;
};

// Who a person in view is (from user.identified; person.left ends it).
struct Presence {
  std::string user_id;  // "" unknown / ambiguous
  std::string status;   // identified | unknown | ambiguous | denied
  std::string method;
  double score = 0;
  double height_m = 0;
  Micros at = 0;
};

struct PeopleOptions {
  double answer_timeout_s = 12.0;       // a question unanswered this long (event time) is dropped
  bool offer_learning = true;           // after "no" to every candidate, offer to learn the person
  bool offer_learning_on_sight = true;  // ... and to a stranger when they come into view
  int name_attempts = 3;          // names heard and denied ("Is your name X?") before giving up
  bool greet = true;              // greet a known person by name when they come into view
  double dialogue_wait_s = 20.0;  // after the dialogue's own question, ask nothing for this long
                                  // (unless a command settles it first)
  int face_image_days = 30;       // the default retention of raw face images (consent may say)
};

// The question the identity dialogue waits on.
struct IdentityQuestion {
  std::string kind;  // confirm_identity | ask_consent | ask_name | confirm_name
  std::string person_id;
  std::string asking;                   // confirm_identity: the user it named
  std::vector<std::string> candidates;  // confirm_identity: who to ask about next
  std::string face_id;
  double height_m = 0;
  std::string name;  // confirm_name: the name heard
  int attempts = 0;  // ask_name / confirm_name: names heard so far
  std::string turn;
  Micros deadline = 0;
};

class People final : public Reducer {
 public:
  explicit People(PeopleOptions options = {});

  std::string_view name() const override { return "people"; }
  int version() const override { return 1; }
  void apply(const Event& e, std::vector<Event>* out) override;
  // {"users": {uid: profile}, "erased": {uid: µs}, "present": {person_id: presence},
  //  "question": {...} | null, "changes": n}
  nlohmann::json snapshot() const override;
  Status restore(const nlohmann::json& snapshot) override;
  std::optional<Micros> wake_at() const override;

  const std::map<std::string, Person>& users() const { return users_; }
  const Person* find(const std::string& user_id) const;
  // The enrolled person with this name (case-insensitive), if any.
  const Person* find_by_name(const std::string& name) const;
  bool erased(const std::string& user_id) const { return erased_.count(user_id) > 0; }
  const std::map<std::string, Micros>& erased_users() const { return erased_; }  // id → when
  const std::map<std::string, Presence>& present() const { return present_; }
  // One person's whole profile for the API: their fields, consent, faces (ids, sources, times;
  // not the templates), and every learned facet. Null when unknown.
  nlohmann::json user_json(const std::string& user_id) const;
  // Counts every change to names, heights and faces (what identification matches against), so a
  // caller can tell whether the gallery moved since it last looked.
  std::int64_t gallery_changes() const { return gallery_changes_; }
  const std::optional<IdentityQuestion>& question() const { return question_; }

 private:
  void identity_reported(const Event& e, std::vector<Event>* out, bool first_sighting);
  void heard(const Event& e, std::vector<Event>* out);
  void ask(const std::string& kind, const std::string& awaits, const std::string& text,
           const std::string& named_user, const Event& cause, std::vector<Event>* out);
  void say(const std::string& text, const std::string& kind, const std::string& named_user,
           const Event& cause, std::vector<Event>* out) const;
  void ask_next_candidate(const Event& cause, std::vector<Event>* out);
  void settle(const std::string& user_id, const std::string& status, const std::string& method,
              const Event& cause, std::vector<Event>* out);

  PeopleOptions options_;
  std::map<std::string, Person> users_;
  std::map<std::string, Micros> erased_;  // user id → when
  std::map<std::string, Presence> present_;
  std::optional<IdentityQuestion> question_;
  Micros now_ = 0;
  Micros dialogue_asked_at_ = 0;  // the dialogue's latest question awaiting an answer, 0: none
  bool dialogue_waiting() const;
  HandProfiles hands_;
  WordMaps words_{WordMap{}};
  PointingProfiles pointing_;
  std::int64_t changes_ = 0;
  std::int64_t gallery_changes_ = 0;
};

// The name in an answer to "What is your name?": the words after "my name is", "i am", "i'm",
// "call me", "it's", or the whole answer; capitalised ("anna smith" → "Anna Smith"). Empty when
// nothing is left.
std::string name_from_answer(const std::vector<std::string>& words);

}  // namespace hri
