// What the speech routes need from perception (DESIGN "Folders": api/ declares small interfaces,
// perception implements them and server/ hands the implementation in).
//
//   POST /api/v1/audio                  a WAV utterance (16 kHz mono 16-bit PCM) as the body;
//                                       ?mode=domain|general|word &user=ID &person=ID
//                                       &append=true|false → 200 {"utterance": speech.utterance
//                                       payload, "seq"?}
//   GET  /api/v1/utterances/{seq}.wav   the robot.say event at seq, spoken by espeak-ng
//   POST /api/v1/users/{id}/word_map/training   prompts + recordings → profile.word_map events
//
// Thread: the router calls these on its blocking-work thread (decoding takes a fraction of the
// utterance's length); implementations must be thread-safe.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/speech_events.h"
#include "storage/events/status.h"

namespace hri {

struct RecogniseRequest {
  std::string mode = "domain";  // domain | general | word (one word of the vocabulary)
  Micros start = 0;             // world time of the first sample (0: the server's clock now)
  std::string source = "upload";
};

// One prompt read aloud in a word-map training session.
struct TrainingRecording {
  std::string prompt;  // the words the person was asked to read
  std::string wav;     // the recording, WAV bytes
};

class SpeechService {
 public:
  virtual ~SpeechService() = default;
  // Decodes and recognises one WAV utterance. InvalidArgument / Corruption / TooLarge (with a
  // message naming what is wrong) for audio that is not a usable WAV; Unavailable when no
  // recogniser could be loaded.
  virtual Result<SpeechUtterance> recognise_wav(std::string_view wav,
                                                const RecogniseRequest& request) = 0;
  // The sentence spoken by espeak-ng as WAV bytes. Unavailable when espeak-ng cannot start.
  virtual Result<std::string> render(const RobotSay& say) = 0;
  // Recognises each recording and learns the word map entries its prompts imply (the
  // profile.word_map payloads to append for the user, and a report of what was heard).
  virtual Result<nlohmann::json> train_word_map(
      const std::string& user_id, const std::vector<TrainingRecording>& recordings) = 0;
};

}  // namespace hri
