// Wiring of the Speech issue's voice and audio into the server: the SpeechService the API's
// speech routes use (api/speech.h), the robot's speaker (every robot.say appended while the
// server runs is spoken on a local ALSA device, in log order, on its own thread) and the live
// microphone (perception/sources/alsa_mic.h).
//
// Recognition: a SpeechInput (server/speech_input.h) holds the one recogniser. The microphone's
// utterances and the source's audio (hear()) are queued to it and become speech.utterance events;
// recognise_wav decodes the upload first (so a bad upload gets its 4xx whatever the recogniser's
// state), then recognises it at once; train_word_map decodes each recording and learns with
// fusion's word-map learner (server/speech_training.h).
//
// Thread-safety: create(), stop() and the destructor from main's thread; the service's methods
// from any thread (the API's blocking-work thread); status_json() from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "api/speech.h"
#include "perception/source.h"
#include "perception/speech/voice.h"
#include "server/speech_input.h"
#include "storage/events/status.h"

namespace hri {

class AlsaMic;
class EventLog;

struct SpeechSettings {
  std::string voice = "en-us";          // default espeak-ng voice (config "voice")
  int rate_wpm = 160;                   // default rate (config "voice_rate_wpm")
  std::int64_t cache_bytes = 16 << 20;  // rendered robot.say WAVs kept (config "voice_cache_bytes")
  std::string speaker;       // ALSA playback device for robot.say ("" = off; config "speaker")
  std::string mic;           // ALSA capture device ("" = off; config "mic", flag --mic)
  double max_upload_s = 60;  // longest POST /api/v1/audio utterance (TooLarge past it)
  bool recognise = true;     // load the recogniser (config "speech_recognition")
  speech::RecognizerOptions recogniser;
};

// The SpeechService of the API. `voice` may be null (espeak-ng could not start): render then
// answers Unavailable. `input` may be null (recognition off): recognition answers Unavailable.
class ServerSpeechService final : public SpeechService {
 public:
  ServerSpeechService(std::shared_ptr<speech::Voice> voice, double max_upload_s,
                      SpeechInput* input);
  Result<SpeechUtterance> recognise_wav(std::string_view wav,
                                        const RecogniseRequest& request) override;
  Result<std::string> render(const RobotSay& say) override;
  Result<nlohmann::json> train_word_map(const std::string& user_id,
                                        const std::vector<TrainingRecording>& recordings) override;

 private:
  Result<speech::Pcm> decode_upload(std::string_view wav) const;
  std::shared_ptr<speech::Voice> voice_;
  double max_upload_s_;
  SpeechInput* input_;  // not owned; may be null
};

class SpeechWiring {
 public:
  // Makes the voice and the service, and starts the speaker and the microphone when configured.
  // Fails (InvalidArgument naming the option) only for a configuration that cannot work: an
  // unknown default voice or a rate out of range. A missing speaker or microphone is reported
  // in status_json() and never stops the server; so is an espeak-ng that cannot start.
  static Result<std::unique_ptr<SpeechWiring>> create(EventLog& log, const SpeechSettings& s);
  ~SpeechWiring();  // stop()
  SpeechWiring(const SpeechWiring&) = delete;
  SpeechWiring& operator=(const SpeechWiring&) = delete;

  std::shared_ptr<SpeechService> service() const { return service_; }
  // Queues audio a frame source captured or synthesised (the simulator's speech) for
  // recognition. Any thread. Busy when the queue is full; Unavailable with recognition off.
  Status hear(AudioClip clip, ClipOrigin origin);
  // Stops the speaker (an utterance being played is cut) and the microphone. Idempotent.
  void stop();
  // For GET /api/v1/health: {"voice": {...}, "speaker": {...}, "mic": {...},
  // "recogniser": SpeechInput::status_json() or {"state": "off"}}.
  nlohmann::json status_json() const;

 private:
  SpeechWiring(EventLog& log, SpeechSettings settings);
  void speak(std::stop_token st, std::int64_t after);

  EventLog& log_;
  SpeechSettings settings_;
  std::shared_ptr<speech::Voice> voice_;  // null when espeak-ng could not start
  std::string voice_error_;
  std::unique_ptr<SpeechInput> input_;  // null with recognition off
  std::shared_ptr<ServerSpeechService> service_;

  mutable std::mutex mutex_;
  std::string speaker_state_ = "off";  // GUARDED_BY(mutex_): off | idle | playing | unavailable
  std::string speaker_error_;          // GUARDED_BY(mutex_): the last device error
  std::int64_t spoken_ = 0;            // GUARDED_BY(mutex_): robot.say played to the end
  std::int64_t unspoken_ = 0;          // GUARDED_BY(mutex_): not played (device or render error)
  std::jthread speaker_;

  std::unique_ptr<AlsaMic> mic_;
  std::string mic_error_;                      // why the microphone did not open
  std::atomic<std::int64_t> unrecognised_{0};  // clips heard with no recogniser to take them
};

}  // namespace hri
