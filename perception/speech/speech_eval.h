// `hri eval speech` (issue "Speech", DESIGN "Evaluation convention"): the pocketsphinx recogniser
// (recognizer.h) measured on data.
//
// Parts of a run:
//   commands   --data DIR in the Speech Commands layout (<word>/<speaker>_nohash_<k>.wav;
//              default ../shared/data/speech-commands-v0.01-mini). Vocabulary: left right stop go
//              up down yes no on off and the digits zero..nine (the other folders are out of
//              vocabulary). Every clip is decoded in word mode (RecognitionMode::kWord: one
//              word of that vocabulary) and, for comparison, in domain mode (the word loop); the
//              confidence (ConfidenceModel: logistic regression of the hypothesised words' llr
//              and acoustic score, labels = "this word is the clip's word") and its threshold
//              are fitted on --train when given, else on the FIT half of a seeded split of the
//              speakers (sorted speaker ids shuffled by Fisher-Yates with mt19937_64(seed), the
//              first half); figures are reported on the other half (or all of --data with
//              --train). The threshold maximises min(keywords/0.85, oov_rejected/0.60) on the
//              fit part (+0.01·(sum) to break ties).
//                keywords      in-vocabulary clips whose accepted words are exactly [the word]
//                oov_rejected  out-of-vocabulary clips with no accepted word
//              The baseline (every hypothesised word accepted: a plain grammar) is scored on the
//              same clips. The domain-mode figures (fitted the same way) are reported beside
//              them (loop_keywords, loop_oov_rejected); the word-mode model becomes the
//              recogniser's word confidence and the domain-mode one its confidence for the
//              sentence part.
//   testdata   Debian's pocketsphinx-testdata recordings with transcripts (goforward.raw,
//              cards/, librivox/) in general mode: word accuracy 1 − (S+D+I)/N over all.
//   sentences  ~30 robot commands (default_sentences()) spoken by espeak-ng in 5 voices, each
//              (sentence, voice) at one of 140/175/210 wpm (cycled), mixed with white noise at
//              20, 10 and 5 dB SNR (seeded), decoded in domain mode with the bundled vocabulary.
//              A prompt's keywords are its words in Vocabulary::keywords(); a keyword is right
//              when the accepted words contain it in order (longest common subsequence). With a
//              WordMapper, it is trained on the voices en, en-us, en+f3 and keyword accuracy is
//              reported on en-gb-scotland and en+m7, before and after mapping.
// Runs: no --data: all three (commands and testdata skip loudly when absent); --data DIR: the
// commands part on DIR; --data sentences: the sentence part alone.
// Last line: `speech: keywords=… [keywords_mapped=…] oov_rejected=… …` where keywords and
// oov_rejected are the commands part's (the sentence part's at 10 dB for --data sentences).
// Thread: any; each call opens its own recogniser.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri::speech {

// A word map plugged in from server/ (fusion's; perception cannot include fusion).
struct WordMapper {
  // (prompt words, heard words) of each training trial.
  std::function<void(const std::vector<
                     std::pair<std::vector<std::string>, std::vector<std::string>>>& prompt_heard)>
      train;
  std::function<std::vector<std::string>(const std::vector<std::string>& heard)> apply;
};

// The sentence part's prompts: commands of thesis Table 6-1 in the bundled vocabulary's words.
const std::vector<std::string>& default_sentences();

// How many of `want` appear in `got` in order (longest common subsequence length).
int aligned_matches(const std::vector<std::string>& want, const std::vector<std::string>& got);

// Word accuracy counts: N = reference words, errors = substitutions + deletions + insertions
// (Levenshtein over words).
int word_errors(const std::vector<std::string>& reference, const std::vector<std::string>& hyp);

Result<EvalOutcome> eval_speech_with(const EvalArgs& args, const WordMapper* mapper);
inline Result<EvalOutcome> eval_speech(const EvalArgs& args) {
  return eval_speech_with(args, nullptr);
}

}  // namespace hri::speech
