// Pronunciations for words cmudict lacks, from espeak-ng's phonemes mapped to ARPAbet.
#include "perception/speech/pronounce.h"

#include <algorithm>
#include <catch2/catch.hpp>

#include "perception/sim/speech.h"
#include "perception/speech/recognizer.h"

using namespace hri::speech;

TEST_CASE("espeak-ng mnemonics map to CMU phones", "[speech][pronounce]") {
  // What espeak-ng 1.51 en-us gives for these words (espeak-ng -q -x -v en-us), and cmudict's own
  // pronunciation where it has one.
  CHECK(arpabet_from_espeak("k'Et#@L").value() == "K EH T AH L");    // kettle, as cmudict
  CHECK(arpabet_from_espeak("m'EZ3").value() == "M EH ZH ER");       // measure, as cmudict
  CHECK(arpabet_from_espeak("T'IN").value() == "TH IH NG");          // thing, as cmudict
  CHECK(arpabet_from_espeak("tS'e@").value() == "CH EH R");          // chair
  CHECK(arpabet_from_espeak("h'aUs").value() == "HH AW S");          // house
  CHECK(arpabet_from_espeak("SI2v'O:n").value() == "SH IH V AO N");  // Siobhan
  CHECK(arpabet_from_espeak("'i:f@").value() == "IY F AH");          // Aoife
  CHECK(arpabet_from_espeak("dZ'VdZ").value() == "JH AH JH");        // judge
  auto bad = arpabet_from_espeak("k'E&t");
  REQUIRE_FALSE(bad.ok());
  CHECK_THAT(bad.status().message(), Catch::Contains("'&'"));
  CHECK_FALSE(arpabet_from_espeak("''").ok());
}

TEST_CASE("cmu_pronunciation asks espeak-ng", "[speech][pronounce]") {
  auto p = cmu_pronunciation("siobhan");
  if (!p.ok() && p.status().code() == hri::Status::Code::kUnavailable) {
    WARN("SKIPPED: espeak-ng unavailable: " << p.status().to_string());
    return;
  }
  REQUIRE(p.ok());
  CHECK(p.value() == "SH IH V AO N");
  auto kettle = cmu_pronunciation("kettle");
  REQUIRE(kettle.ok());
  CHECK(kettle.value() == "K EH T AH L");
}

TEST_CASE("A name cmudict lacks joins the grammar with espeak-ng's pronunciation",
          "[speech][pronounce]") {
  auto base = Vocabulary::builtin();
  REQUIRE(base.ok());
  auto rec = Recognizer::open({}, *base);
  if (!rec.ok() && rec.status().code() == hri::Status::Code::kUnavailable) {
    WARN("SKIPPED: pocketsphinx's en-us model is missing: " << rec.status().to_string());
    return;
  }
  REQUIRE(rec.ok());
  Vocabulary v = *base;
  REQUIRE(v.add("people", "aoife").ok());  // not in cmudict-en-us
  REQUIRE((*rec)->set_vocabulary(v).ok());
  const auto missing = (*rec)->missing_words();
  CHECK(std::find(missing.begin(), missing.end(), "aoife") == missing.end());
  const auto pronounced = (*rec)->pronounced_words();
  REQUIRE(pronounced.count("aoife") == 1);
  CHECK(pronounced.at("aoife") == "IY F AH");
  // Said alone, the name is heard as itself in word mode (one word of the vocabulary).
  auto said = hri::sim::synthesize_speech("aoife", "en-us", 150);
  REQUIRE(said.ok());
  auto r = (*rec)->recognise(said->samples, RecognitionMode::kWord);
  REQUIRE(r.ok());
  std::vector<std::string> heard;
  for (const auto* part : {&r->words, &r->rejected})
    for (const auto& w : *part) heard.push_back(w.text);
  CHECK(std::find(heard.begin(), heard.end(), "aoife") != heard.end());
}
