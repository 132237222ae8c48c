#include "server/speech_input.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>

#include "fusion/event_user.h"
#include "perception/sim/speech.h"
#include "storage/event_log.h"

namespace hri {
namespace {

std::string lower_field(const nlohmann::json& payload, const char* key) {
  if (!payload.is_object()) return {};
  auto it = payload.find(key);
  if (it == payload.end() || !it->is_string()) return {};
  std::string s = it->get<std::string>();
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string first_field(const nlohmann::json& payload, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    std::string v = lower_field(payload, k);
    if (!v.empty()) return v;
  }
  return {};
}

// Adds an entry when the vocabulary accepts it (a name with digits or symbols is left out).
void add_quietly(speech::Vocabulary* v, const char* cls, const std::string& entry) {
  if (!entry.empty()) (void)v->add(cls, entry);
}

SpokenWordEvent to_word(const speech::RecognisedWord& w, Micros start) {
  SpokenWordEvent e;
  e.text = w.text;
  e.confidence = w.confidence;
  e.start = start + static_cast<Micros>(w.start_s * 1e6);
  e.end = start + static_cast<Micros>(w.end_s * 1e6);
  return e;
}

constexpr char kRecogniserName[] = "pocketsphinx 5prealpha en-us";
constexpr Micros kSecond = 1000000;
constexpr Micros kNameAnswer = 15 * kSecond;  // how long after the question an answer counts

}  // namespace

const std::vector<std::string>& VocabularyFold::types() {
  static const std::vector<std::string> t = {"object.registered", "object.removed", "place.defined",
                                             "place.removed",     "user.enrolled",  "user.erased",
                                             kProfileWordMap};
  return t;
}

bool VocabularyFold::apply(const Event& e) {
  const nlohmann::json& p = e.payload;
  if (e.type == "object.registered") {
    const std::string id = first_field(p, {"id", "object_id"});
    Object o{first_field(p, {"type"}), first_field(p, {"colour", "color"}), {}};
    // The surface it stands on, as a region word names it: "table1" → "table"; none and at
    // floor height → "floor" (fusion's region words, fusion/prs.cpp).
    std::string place = first_field(p, {"place"});
    while (!place.empty() && std::isdigit(static_cast<unsigned char>(place.back())))
      place.pop_back();
    const auto& pos = p.contains("position") ? p["position"] : nlohmann::json();
    const bool low = pos.is_object() && pos.value("z", 1.0) < 0.05;
    o.surface = !place.empty() ? place : (low ? "floor" : "");
    if (id.empty() && o.type.empty()) return false;
    objects_[id.empty() ? std::to_string(e.seq) : id] = o;
    return true;
  }
  if (e.type == "object.removed") {
    return objects_.erase(first_field(p, {"id", "object_id"})) > 0;
  }
  if (e.type == "place.defined") {
    const std::string name = first_field(p, {"name"});
    return !name.empty() && places_.insert(name).second;
  }
  if (e.type == "place.removed") return places_.erase(first_field(p, {"name"})) > 0;
  if (e.type == "user.enrolled") {
    const std::string name = first_field(p, {"name"});
    const std::string user = event_user_id(e);
    if (name.empty() || user.empty()) return false;
    people_[user] = name;
    return true;
  }
  bool changed = false;
  if (e.type == "user.erased") changed = people_.erase(event_user_id(e)) > 0;
  if (WordMaps::folds(e)) {
    const std::int64_t before = maps_.changes();
    std::vector<Event> unused;
    maps_.apply(e, &unused);
    changed |= maps_.changes() != before;
  }
  return changed;
}

speech::Vocabulary VocabularyFold::compose(const speech::Vocabulary& base) const {
  speech::Vocabulary v = base;
  // Once the world model names objects (or places), they are the ones the robot can act on, and
  // every other type, colour or place in the grammar is only one more thing a noisy clip can be
  // heard as ("that cup" heard as "my phone"): the base's lists give way to the world's.
  if (!objects_.empty()) v.objects.clear(), v.colours.clear();
  if (!objects_.empty() || !places_.empty()) v.places.clear();
  for (const auto& [id, o] : objects_) {
    add_quietly(&v, "objects", o.type);
    add_quietly(&v, "colours", o.colour);
    add_quietly(&v, "places", o.surface);
  }
  for (const std::string& p : places_) add_quietly(&v, "places", p);
  for (const auto& [user, name] : people_) add_quietly(&v, "people", name);
  for (const auto& [user, map] : maps_.users())
    for (const auto& [heard, entry] : map) add_quietly(&v, "extra", heard);
  return v;
}

SpeechUtterance to_utterance(const speech::Recognition& r, Micros start,
                             const std::string& source) {
  SpeechUtterance u;
  for (const auto& w : r.words) u.words.push_back(to_word(w, start));
  for (const auto& w : r.rejected) u.rejected.push_back(to_word(w, start));
  u.start = start;
  u.end = start + static_cast<Micros>(r.duration_s * 1e6);
  u.source = source;
  u.mode = speech::mode_name(r.mode);
  u.recogniser = kRecogniserName;
  u.vocabulary = r.vocabulary_id;
  return u;
}

SpeechInput::SpeechInput(EventLog& log, SpeechInputOptions options)
    : log_(log), options_(std::move(options)) {}

SpeechInput::~SpeechInput() { stop(); }

void SpeechInput::start() {
  worker_ = std::jthread([this](std::stop_token st) { work(st); });
  follower_ = std::jthread([this](std::stop_token st) { follow(st); });
}

void SpeechInput::stop() {
  if (follower_.joinable()) {
    follower_.request_stop();
    follower_.join();
  }
  if (worker_.joinable()) {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    cv_.notify_all();
    worker_.join();
  }
}

Status SpeechInput::submit(AudioClip clip, ClipOrigin origin) {
  std::lock_guard lock(mutex_);
  if (stopping_) return Status::Unavailable("speech input is stopping");
  if (queue_.size() >= options_.queue_limit) {
    ++dropped_;
    return Status::Busy("speech queue is full (" + std::to_string(queue_.size()) + " clips)");
  }
  queue_.push_back({std::move(clip), std::move(origin)});
  cv_.notify_one();
  return Status::Ok();
}

std::shared_ptr<speech::Recognizer> SpeechInput::recogniser() const {
  std::lock_guard lock(mutex_);
  return recogniser_;
}

Result<SpeechUtterance> SpeechInput::recognise_now(const std::vector<std::int16_t>& samples,
                                                   speech::RecognitionMode mode, Micros start,
                                                   const std::string& source) {
  std::shared_ptr<speech::Recognizer> rec;
  {
    std::lock_guard lock(mutex_);
    if (!recogniser_) {
      return Status::Unavailable(state_ == "failed"
                                     ? "the speech recogniser failed to load: " + message_
                                     : "the speech recogniser is still loading; try again");
    }
    rec = recogniser_;
  }
  auto r = rec->recognise(samples, mode);
  if (!r.ok()) return r.status();
  return to_utterance(*r, start, source);
}

Status SpeechInput::apply_vocabulary() {
  std::shared_ptr<speech::Recognizer> rec = recogniser();
  if (!rec) return Status::Ok();  // the worker applies it once loaded
  speech::Vocabulary v = fold_.compose(base_);
  vocabulary_dirty_ = false;
  Status s = v.id() == rec->vocabulary_id() ? Status::Ok() : rec->set_vocabulary(v);
  vocabulary_words_ = static_cast<std::int64_t>(v.words().size());
  vocabulary_missing_ = static_cast<std::int64_t>(rec->missing_words().size());
  {
    std::lock_guard lock(mutex_);
    vocabulary_id_ = rec->vocabulary_id();
  }
  return s;
}

void SpeechInput::work(std::stop_token) {
  auto base = speech::Vocabulary::builtin();
  Result<std::unique_ptr<speech::Recognizer>> rec =
      base.ok() ? speech::Recognizer::open(options_.recogniser, *base) : base.status();
  {
    std::lock_guard lock(mutex_);
    if (rec.ok()) {
      recogniser_ = std::move(*rec);
      state_ = "ready";
      vocabulary_id_ = recogniser_->vocabulary_id();
    } else {
      state_ = "failed";
      message_ = rec.status().to_string();
      std::fprintf(stderr, "hri: speech recognition off: %s\n", message_.c_str());
    }
  }
  if (base.ok()) {
    std::lock_guard vlock(vocab_mutex_);
    base_ = *base;
    if (Status s = apply_vocabulary(); !s.ok())
      std::fprintf(stderr, "hri: speech vocabulary: %s\n", s.to_string().c_str());
  }
  for (;;) {
    Job job;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, and everything queued is done
      job = std::move(queue_.front());
      queue_.pop_front();
    }
    recognise_job(std::move(job));
  }
}

void SpeechInput::recognise_job(Job job) {
  const AudioClip& clip = job.clip;
  SpeechUtterance u;
  if (clip.samples.empty()) {
    // The simulator's fast_speech mode: the script's words with estimated times, no audio.
    const double duration =
        0.25 + 0.4 * static_cast<double>(std::count(clip.text.begin(), clip.text.end(), ' ') + 1);
    for (const sim::SpokenWord& w : sim::estimate_words(clip.text, duration)) {
      u.words.push_back({w.word, 1.0, clip.start_us + static_cast<Micros>(w.start_s * 1e6),
                         clip.start_us + static_cast<Micros>(w.end_s * 1e6)});
    }
    u.start = clip.start_us;
    u.end = clip.start_us + static_cast<Micros>(duration * 1e6);
    u.source = job.origin.source;
    u.mode = "domain";
    u.recogniser = "simulator script (fast_speech: the words as scripted)";
  } else {
    std::shared_ptr<speech::Recognizer> rec = recogniser();
    if (!rec) {
      std::lock_guard lock(mutex_);
      ++failed_;
      return;
    }
    // The answer to "What is your name?" (a clip starting within kNameAnswer of the question)
    // in name mode, once (general mode when the vocabulary has no names); everything else in
    // the domain mode.
    speech::RecognitionMode mode = speech::RecognitionMode::kDomain;
    const Micros asked = name_asked_at_.load();
    if (asked > 0 && clip.start_us >= asked - kSecond && clip.start_us <= asked + kNameAnswer) {
      mode = speech::RecognitionMode::kName;
      name_asked_at_ = 0;
    }
    const auto t0 = std::chrono::steady_clock::now();
    auto r = rec->recognise(clip.samples, mode);
    if (!r.ok() && r.status().code() == Status::Code::kNotSupported &&
        mode == speech::RecognitionMode::kName)
      r = rec->recognise(clip.samples, speech::RecognitionMode::kGeneral);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r.ok()) {
      std::lock_guard lock(mutex_);
      if (++failed_ <= 10)
        std::fprintf(stderr, "hri: speech not recognised: %s\n", r.status().to_string().c_str());
      return;
    }
    u = to_utterance(*r, clip.start_us, job.origin.source);
    std::lock_guard lock(mutex_);
    const double audio_s = r->duration_s > 0 ? r->duration_s : 1e-3;
    rtf_ = recognised_ == 0 ? secs / audio_s : 0.9 * rtf_ + 0.1 * secs / audio_s;
  }
  // clip.speaker is the simulator's ground truth (a scenario id), not a tracked person: not used.
  Event e;
  e.type = kSpeechUtterance;
  e.source = options_.label;
  e.session = job.origin.session;
  e.mode = job.origin.mode;
  e.user_id = job.origin.user_id;
  e.occurred_at = u.start;
  e.payload = u;
  auto not_stored = [this](const Status& s) {
    std::lock_guard lock(mutex_);
    if (++failed_ <= 10)
      std::fprintf(stderr, "hri: speech.utterance not stored: %s\n", s.to_string().c_str());
  };
  // Refused at once (an event the catalogue rejects) or failed later: counted and said.
  Status queued = log_.append_async({std::move(e)}, [not_stored](Result<AppendResult> r) {
    if (!r.ok()) not_stored(r.status());
  });
  if (!queued.ok()) not_stored(queued);
  std::lock_guard lock(mutex_);
  ++recognised_;
}

void SpeechInput::follow(std::stop_token st) {
  EventLog::SubscribeOptions so;
  so.after = 0;
  so.types = VocabularyFold::types();
  so.types.push_back("dialogue.prompt");
  auto sub = log_.subscribe(so);
  while (!st.stop_requested()) {
    auto r = sub->next(256, std::chrono::milliseconds(100));
    if (!r.ok()) return;  // the log closed
    std::lock_guard vlock(vocab_mutex_);
    for (const EventPtr& e : *r) {
      if (e->type == "dialogue.prompt") {
        // "What is your name?": a name is no command word, so the answer is heard in general
        // mode; any other question ends that.
        const std::string awaits = e->payload.value("awaits", "none");
        if (awaits == "name")
          name_asked_at_ = e->occurred_at;
        else if (awaits != "none")
          name_asked_at_ = 0;
        continue;
      }
      vocabulary_dirty_ |= fold_.apply(*e);
    }
    if (vocabulary_dirty_ && recogniser()) {
      if (Status s = apply_vocabulary(); !s.ok())
        std::fprintf(stderr, "hri: speech vocabulary: %s\n", s.to_string().c_str());
    }
  }
}

nlohmann::json SpeechInput::status_json() const {
  std::lock_guard lock(mutex_);
  nlohmann::json j = {{"state", state_},
                      {"vocabulary",
                       {{"id", vocabulary_id_},
                        {"words", vocabulary_words_.load()},
                        {"missing", vocabulary_missing_.load()}}},
                      {"queued", queue_.size()},
                      {"recognised", recognised_},
                      {"dropped", dropped_},
                      {"failed", failed_},
                      {"rtf", rtf_}};
  // The general LM (free speech) loads on the first clip that asks for it (recognizer.h).
  if (recogniser_) j["general_mode"] = recogniser_->general_loaded() ? "loaded" : "on first use";
  if (!message_.empty()) j["message"] = message_;
  return j;
}

}  // namespace hri
