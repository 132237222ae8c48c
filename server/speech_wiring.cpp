#include "server/speech_wiring.h"

#include <chrono>
#include <cstdio>

#include "perception/sources/alsa_mic.h"
#include "perception/speech/wav.h"
#include "server/speech_training.h"
#include "storage/event_log.h"
#include "storage/events/speech_events.h"

namespace hri {

ServerSpeechService::ServerSpeechService(std::shared_ptr<speech::Voice> voice, double max_upload_s,
                                         SpeechInput* input)
    : voice_(std::move(voice)), max_upload_s_(max_upload_s), input_(input) {}

Result<speech::Pcm> ServerSpeechService::decode_upload(std::string_view wav) const {
  speech::WavLimits limits;
  limits.max_duration_s = max_upload_s_;
  limits.required_rate = speech::kRecogniserRate;
  return speech::decode_wav(wav, limits);
}

Result<SpeechUtterance> ServerSpeechService::recognise_wav(std::string_view wav,
                                                           const RecogniseRequest& request) {
  auto pcm = decode_upload(wav);
  if (!pcm.ok()) return pcm.status();
  if (!input_) return Status::Unavailable("speech recognition is off (speech_recognition false)");
  speech::RecognitionMode mode = speech::RecognitionMode::kDomain;
  if (request.mode == "general")
    mode = speech::RecognitionMode::kGeneral;
  else if (request.mode == "word")
    mode = speech::RecognitionMode::kWord;  // one word of the vocabulary: "yes", a digit
  else if (request.mode == "name")
    mode = speech::RecognitionMode::kName;  // "my name is …", among the vocabulary's names
  else if (request.mode != "domain" && !request.mode.empty())
    return Status::InvalidArgument("mode must be domain, general, word or name", "/query/mode");
  // An upload is an utterance that has just ended, unless the client says when it began.
  const Micros start = request.start != 0
                           ? request.start
                           : now_micros() - static_cast<Micros>(pcm->duration_s() * 1e6);
  return input_->recognise_now(pcm->samples, mode, start, request.source);
}

Result<std::string> ServerSpeechService::render(const RobotSay& say) {
  if (!voice_) return Status::Unavailable("the robot's voice is off: espeak-ng could not start");
  return voice_->render(say);
}

Result<nlohmann::json> ServerSpeechService::train_word_map(
    const std::string& /*user_id*/, const std::vector<TrainingRecording>& recordings) {
  std::vector<PromptRecording> decoded;
  for (size_t i = 0; i < recordings.size(); ++i) {
    auto pcm = decode_upload(recordings[i].wav);
    if (!pcm.ok())
      return pcm.status().with_context("recording " + std::to_string(i),
                                       "/recordings/" + std::to_string(i) + "/wav_base64");
    decoded.push_back({recordings[i].prompt, std::to_string(i), std::move(pcm->samples)});
  }
  if (!input_) return Status::Unavailable("speech recognition is off (speech_recognition false)");
  std::shared_ptr<speech::Recognizer> rec = input_->recogniser();
  if (!rec) return Status::Unavailable("the speech recogniser is still loading; try again");
  auto vocabulary = speech::Vocabulary::builtin();
  if (!vocabulary.ok()) return vocabulary.status();
  WordMapLearnOptions lo;
  lo.trained_from = "api";
  auto trained = hri::train_word_map(*rec, decoded, vocabulary_keywords(*vocabulary), lo);
  if (!trained.ok()) return trained.status();
  nlohmann::json entries = nlohmann::json::array();
  for (const ProfileWordMap& e : trained->learning.entries) entries.push_back(e);
  return nlohmann::json{{"entries", entries}, {"report", trained->report}};
}

SpeechWiring::SpeechWiring(EventLog& log, SpeechSettings settings)
    : log_(log), settings_(std::move(settings)) {}

Result<std::unique_ptr<SpeechWiring>> SpeechWiring::create(EventLog& log, const SpeechSettings& s) {
  std::unique_ptr<SpeechWiring> w(new SpeechWiring(log, s));
  speech::VoiceOptions vo;
  vo.voice = s.voice;
  vo.rate_wpm = s.rate_wpm;
  vo.cache_bytes = static_cast<std::size_t>(std::max<std::int64_t>(0, s.cache_bytes));
  auto voice = speech::Voice::create(vo);
  if (!voice.ok()) {
    if (voice.status().code() == Status::Code::kInvalidArgument)
      return voice.status().with_context(
          "config option '" +
          std::string(voice.status().field() == "/rate_wpm" ? "voice_rate_wpm" : "voice") + "'");
    w->voice_error_ = voice.status().message();
    std::fprintf(stderr, "hri: the robot's voice is off: %s\n", w->voice_error_.c_str());
  } else {
    w->voice_ = std::move(*voice);
  }
  if (s.recognise) {
    SpeechInputOptions io;
    io.recogniser = s.recogniser;
    w->input_ = std::make_unique<SpeechInput>(log, io);
    w->input_->start();  // loads the recogniser on its own thread
  }
  w->service_ = std::make_shared<ServerSpeechService>(w->voice_, s.max_upload_s, w->input_.get());

  if (!s.speaker.empty()) {
    w->speaker_state_ = "idle";
    const std::int64_t after = log.last_seq();
    w->speaker_ = std::jthread([p = w.get(), after](std::stop_token st) { p->speak(st, after); });
  }
  if (!s.mic.empty()) {
    MicOptions mo;
    mo.device = s.mic;
    SpeechWiring* self = w.get();
    auto mic = AlsaMic::open(mo, [self](AudioClip clip) {
      ClipOrigin origin;
      origin.source = "microphone";
      origin.session = "speech-mic";
      (void)self->hear(std::move(clip), origin);
    });
    if (!mic.ok()) {
      w->mic_error_ = mic.status().message();
      std::fprintf(stderr, "hri: no microphone: %s\n", w->mic_error_.c_str());
    } else {
      w->mic_ = std::move(*mic);
    }
  }
  return w;
}

SpeechWiring::~SpeechWiring() { stop(); }

Status SpeechWiring::hear(AudioClip clip, ClipOrigin origin) {
  if (!input_) {
    unrecognised_.fetch_add(1);
    return Status::Unavailable("speech recognition is off");
  }
  Status s = input_->submit(std::move(clip), std::move(origin));
  if (!s.ok()) unrecognised_.fetch_add(1);
  return s;
}

void SpeechWiring::stop() {
  if (speaker_.joinable()) {
    speaker_.request_stop();
    speaker_.join();
  }
  if (mic_) mic_->stop();
  if (input_) input_->stop();  // what was heard is recognised and appended first
}

void SpeechWiring::speak(std::stop_token st, std::int64_t after) {
  // Only what is said from now on: a restarted server does not repeat the past.
  EventLog::SubscribeOptions so;
  so.after = after;
  so.types = {kRobotSay};
  auto sub = log_.subscribe(so);
  if (!sub) return;
  std::string reported;  // the device error last printed, so each is printed once
  while (!st.stop_requested()) {
    auto batch = sub->next(16, std::chrono::milliseconds(100));
    if (!batch.ok()) return;  // the log closed
    for (const EventPtr& e : *batch) {
      if (st.stop_requested()) return;
      Status s;
      speech::Pcm pcm;
      try {
        auto wav = service_->render(e->payload.get<RobotSay>());
        if (!wav.ok()) {
          s = wav.status();
        } else {
          speech::WavLimits any;
          any.required_rate = 0;
          any.max_duration_s = 3600;
          auto decoded = speech::decode_wav(*wav, any);
          if (decoded.ok())
            pcm = std::move(*decoded);
          else
            s = decoded.status();
        }
      } catch (const nlohmann::json::exception& ex) {
        s = Status::Corruption(std::string("robot.say does not decode: ") + ex.what());
      }
      if (s.ok()) {
        {
          std::lock_guard<std::mutex> lock(mutex_);
          speaker_state_ = "playing";
        }
        s = speech::play_on_device(settings_.speaker, pcm, st);
      }
      std::lock_guard<std::mutex> lock(mutex_);
      if (s.ok()) {
        ++spoken_;
        speaker_state_ = "idle";
        speaker_error_.clear();
        continue;
      }
      ++unspoken_;
      speaker_state_ = s.code() == Status::Code::kUnavailable ? "unavailable" : "idle";
      speaker_error_ = "robot.say " + std::to_string(e->seq) + ": " + s.message();
      if (s.message() != reported) {
        reported = s.message();
        std::fprintf(stderr, "hri: speaker: %s\n", speaker_error_.c_str());
      }
    }
  }
}

nlohmann::json SpeechWiring::status_json() const {
  nlohmann::json voice = {{"default", settings_.voice}, {"rate_wpm", settings_.rate_wpm}};
  if (voice_) {
    const speech::Voice::Stats vs = voice_->stats();
    voice["state"] = "ready";
    voice["syntheses"] = vs.syntheses;
    voice["cache_hits"] = vs.cache_hits;
    voice["cache_bytes"] = vs.cache_bytes;
  } else {
    voice["state"] = "unavailable";
    voice["error"] = voice_error_;
  }
  nlohmann::json speaker;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    speaker = {{"device",
                settings_.speaker.empty() ? nlohmann::json() : nlohmann::json(settings_.speaker)},
               {"state", speaker_state_},
               {"spoken", spoken_},
               {"unspoken", unspoken_}};
    if (!speaker_error_.empty()) speaker["error"] = speaker_error_;
  }
  nlohmann::json mic = {
      {"device", settings_.mic.empty() ? nlohmann::json() : nlohmann::json(settings_.mic)}};
  if (mic_) {
    const AlsaMic::Stats ms = mic_->stats();
    mic["state"] = ms.state;
    mic["utterances"] = ms.utterances;
    mic["overruns"] = ms.overruns;
    mic["noise_floor_dbfs"] = ms.noise_floor_dbfs;
    if (!ms.error.empty()) mic["error"] = ms.error;
  } else {
    mic["state"] = settings_.mic.empty() ? "off" : "unavailable";
    if (!mic_error_.empty()) mic["error"] = mic_error_;
  }
  mic["unrecognised"] = unrecognised_.load();
  nlohmann::json recogniser = input_ ? input_->status_json() : nlohmann::json{{"state", "off"}};
  return {{"voice", voice}, {"speaker", speaker}, {"mic", mic}, {"recogniser", recogniser}};
}

}  // namespace hri
