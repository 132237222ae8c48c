// Speech into the log (issue "Speech"): audio clips from the simulator's scripted speech, the
// live microphone or files are recognised on a worker thread into speech.utterance events, and
// the recogniser's domain vocabulary follows the log: the bundled default, whose object types,
// colours and places give way to those of the registered objects and places once there are any
// (VocabularyFold), plus the names of enrolled people and the heard side of every word map (so
// "cop" can be heard and fusion can map it), regenerated when any of them changes.
//
// The recogniser loads on the worker thread (a few seconds), so the server starts at once; until
// it is ready, clips wait in the queue and recognise_now() answers Unavailable ("loading").
// Thread-safety: submit(), recognise_now() and status_json() from any thread; start()/stop() from
// the owning thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "fusion/word_map.h"
#include "perception/source.h"
#include "perception/speech/recognizer.h"
#include "perception/speech/vocabulary.h"
#include "storage/events/event.h"
#include "storage/events/speech_events.h"
#include "storage/events/status.h"

namespace hri {

class EventLog;

// The vocabulary the log implies. Reads the payload fields the owning issues define
// (object.registered {id, type, colour, place, position}, object.removed {id}, place.defined /
// place.removed {name}, user.enrolled {name}) leniently: an event without the field adds
// nothing. Word maps (profile.word_map, user.erased) are folded by fusion's WordMaps.
// compose(): the base vocabulary with the names people and word maps add; once any object is
// registered, the object types and colours are the registered objects' alone, and once objects
// or places are, the places are the defined places and the surfaces objects stand on ("table"
// for table1, "floor"), not the base's lists.
class VocabularyFold {
 public:
  static const std::vector<std::string>& types();  // the event types it reads
  // Folds one event; true when compose() may give another vocabulary.
  bool apply(const Event& e);
  speech::Vocabulary compose(const speech::Vocabulary& base) const;

 private:
  struct Object {
    std::string type, colour;
    std::string surface;  // the region word of where it stands ("table", "floor"), or ""
  };
  std::map<std::string, Object> objects_;      // object id → type and colour
  std::set<std::string> places_;               // place names
  std::map<std::string, std::string> people_;  // user id → name
  WordMaps maps_{WordMap{}};  // every person's word map (fusion's fold; no generic table)
};

// Where a clip came from, for its event.
struct ClipOrigin {
  std::string source = "microphone";  // the payload's source: microphone | simulator | file
  Mode mode = Mode::kLive;
  std::string session = "speech";
  std::optional<std::string> user_id;
};

struct SpeechInputOptions {
  speech::RecognizerOptions recogniser;
  std::size_t queue_limit = 64;  // clips waiting; more are dropped and counted
  std::string label = "speech";  // the envelope's source
};

// The payload of one recognition whose first sample is at `start` (µs): word times are
// start + the recogniser's offsets (DESIGN "Time").
SpeechUtterance to_utterance(const speech::Recognition& r, Micros start, const std::string& source);

class SpeechInput {
 public:
  SpeechInput(EventLog& log, SpeechInputOptions options);
  ~SpeechInput();  // stop()
  SpeechInput(const SpeechInput&) = delete;
  SpeechInput& operator=(const SpeechInput&) = delete;

  // Starts the worker (which loads the recogniser) and the vocabulary follower.
  void start();
  void stop();  // idempotent; clips still queued are recognised first

  // Queues a clip for recognition. Busy when the queue is full (the clip is dropped and counted).
  Status submit(AudioClip clip, ClipOrigin origin);
  // Recognises 16 kHz mono samples now (the API's POST /audio), in `mode`, and returns the
  // payload; nothing is appended. Unavailable while the recogniser loads or when it failed to.
  Result<SpeechUtterance> recognise_now(const std::vector<std::int16_t>& samples,
                                        speech::RecognitionMode mode, Micros start,
                                        const std::string& source);
  // The recogniser once loaded (nullptr before), e.g. for word-map training.
  std::shared_ptr<speech::Recognizer> recogniser() const;

  // {state: loading|ready|failed, message?, vocabulary: {id, words, missing}, queued, recognised,
  //  dropped, failed, rtf (decode s / audio s, mean of the last clips)}
  nlohmann::json status_json() const;

 private:
  struct Job {
    AudioClip clip;
    ClipOrigin origin;
  };
  void work(std::stop_token st);
  void follow(std::stop_token st);
  void recognise_job(Job job);
  Status apply_vocabulary();  // compose and hand to the recogniser (vocab_mutex_ held)

  EventLog& log_;
  SpeechInputOptions options_;
  speech::Vocabulary base_;

  mutable std::mutex mutex_;  // guards everything below up to the threads
  std::condition_variable cv_;
  std::deque<Job> queue_;
  std::shared_ptr<speech::Recognizer> recogniser_;
  std::string state_ = "loading";
  std::string message_;
  std::int64_t recognised_ = 0, dropped_ = 0, failed_ = 0;
  double rtf_ = 0;
  bool stopping_ = false;

  std::mutex vocab_mutex_;  // guards fold_ and pending_vocabulary_
  VocabularyFold fold_;
  bool vocabulary_dirty_ = false;
  std::atomic<std::int64_t> vocabulary_words_{0}, vocabulary_missing_{0};
  // When the people reducer last asked "What is your name?" (dialogue.prompt awaits name), event
  // time; 0: no name awaited. The next clip from then is recognised in general mode.
  std::atomic<Micros> name_asked_at_{0};
  std::string vocabulary_id_;  // GUARDED_BY(mutex_)

  std::jthread worker_, follower_;
};

}  // namespace hri
