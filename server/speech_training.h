// Word-map training (thesis 6.2.1): a person reads known prompts, the recogniser decodes each
// recording in the domain mode, and fusion's learner (fusion/word_map.h) proposes the
// profile.word_map entries the misheard words imply. Used by `hri speech train` and by
// POST /api/v1/users/{id}/word_map/training (through server/speech_wiring.h).
//
// A prompts file names one recording a line, in either of two forms:
//   goforward<TAB>go forward ten meters          (file name, tab, the prompt)
//   go forward ten meters (goforward)            (the CMU transcription form)
// Blank lines and lines starting with '#' are skipped. The recording is DIR/<name>.wav, or
// DIR/<name>.raw (16 kHz raw), or DIR/<name> when the name has an extension.
// Pure functions over their arguments; the recogniser serialises itself.
#pragma once

#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "fusion/word_map.h"
#include "perception/speech/recognizer.h"
#include "storage/events/status.h"

namespace hri {

struct PromptRecording {
  std::string prompt;                 // what the person was asked to read
  std::string name;                   // the recording's name (file) for the report
  std::vector<std::int16_t> samples;  // 16 kHz mono
};

// Reads `prompts_file` and the recordings it names from `audio_dir`. InvalidArgument naming the
// line for a malformed line; the audio's own error (naming the file) for a missing or bad file.
Result<std::vector<PromptRecording>> read_prompt_recordings(const std::string& prompts_file,
                                                            const std::string& audio_dir);

// Decodes every recording (domain mode) and learns the map. The report (to_json of the learning)
// gains "recordings": [{name, prompt, heard: [{text, confidence}]}].
struct SpeechTraining {
  WordMapLearning learning;
  nlohmann::json report;
};
Result<SpeechTraining> train_word_map(speech::Recognizer& recogniser,
                                      const std::vector<PromptRecording>& recordings,
                                      const std::set<std::string>& keywords,
                                      const WordMapLearnOptions& options);

// The keywords of a vocabulary (every class but function words and the heard side of maps), one
// word each (phrases split).
std::set<std::string> vocabulary_keywords(const speech::Vocabulary& vocabulary);

// `hri speech train --user U --prompts FILE --audio DIR [--db PATH] [--replace] [--dry-run]`.
int speech_command(const std::vector<std::string>& args);

}  // namespace hri
