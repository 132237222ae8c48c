// Pronunciations for words the recogniser's dictionary (cmudict-en-us) lacks: a person's name
// ("Aoife"), a new object type. espeak-ng's letter-to-sound rules give its phonemes; they are
// mapped to the CMU/ARPAbet phone set of the en-us acoustic model, so Recognizer can add the word
// (ps_add_word) instead of leaving it out of the grammar. Pure apart from espeak-ng, which
// serialises itself; any thread.
#pragma once

#include <string>
#include <string_view>

#include "storage/events/status.h"

namespace hri::speech {

// ARPAbet phones ("K EH T AH L") for espeak-ng's ASCII phoneme mnemonics of ONE word
// ("k'Et#@L"): stress, length and syllable marks dropped, diphthongs and r-coloured vowels mapped
// to their CMU phones (aI → AY, e@ → EH R, 3: → ER, @L → AH L, ...). InvalidArgument naming the
// first mnemonic it does not know, or when nothing is left.
Result<std::string> arpabet_from_espeak(std::string_view espeak_phonemes);

// The pronunciation of `word` as en-us espeak-ng says it, in ARPAbet. A multi-word entry gets the
// phones of its words in a row.
Result<std::string> cmu_pronunciation(const std::string& word);

}  // namespace hri::speech
