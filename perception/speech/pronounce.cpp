#include "perception/speech/pronounce.h"

#include <array>
#include <utility>

#include "perception/speech/espeak.h"

namespace hri::speech {
namespace {

// espeak-ng en-us mnemonics → CMU phones, longest first where one is a prefix of another.
constexpr std::array<std::pair<std::string_view, std::string_view>, 58> kMap = {{
    {"aI@", "AY ER"}, {"aU@", "AW ER"}, {"i@3", "IH R"}, {"e@", "EH R"}, {"i@", "IH R"},
    {"U@", "UH R"},   {"A@", "AA R"},   {"O@", "AO R"},  {"o@", "AO R"}, {"3:", "ER"},
    {"@L", "AH L"},   {"@N", "AH N"},   {"@M", "AH M"},  {"aI", "AY"},   {"aU", "AW"},
    {"eI", "EY"},     {"oU", "OW"},     {"OI", "OY"},    {"dZ", "JH"},   {"tS", "CH"},
    {"i:", "IY"},     {"u:", "UW"},     {"O:", "AO"},    {"A:", "AA"},   {"aa", "AE"},
    {"a#", "AH"},     {"3", "ER"},      {"@", "AH"},     {"i", "IY"},    {"I", "IH"},
    {"u", "UW"},      {"U", "UH"},      {"O", "AO"},     {"A", "AA"},    {"0", "AA"},
    {"V", "AH"},      {"E", "EH"},      {"a", "AE"},     {"e", "EH"},    {"o", "OW"},
    {"N", "NG"},      {"T", "TH"},      {"D", "DH"},     {"S", "SH"},    {"Z", "ZH"},
    {"j", "Y"},       {"w", "W"},       {"r", "R"},      {"l", "L"},     {"L", "L"},
    {"h", "HH"},      {"n", "N"},       {"m", "M"},      {"x", "K"},     {"C", "HH"},
    {"W", "W"},       {"Q", "AA"},      {"y", "IY"},
}};

constexpr std::string_view kConsonants = "pbtdkgfvsz";

}  // namespace

Result<std::string> arpabet_from_espeak(std::string_view ph) {
  std::string out;
  auto emit = [&](std::string_view phones) {
    if (!out.empty()) out += ' ';
    out += phones;
  };
  for (std::size_t i = 0; i < ph.size();) {
    const char c = ph[i];
    // Stress (' ,), syllable and word boundaries (- _ space), length (:), and espeak's variant
    // markers (# and digits after a phoneme; 3 and 0 are vowels) carry no phone of their own.
    if (c == '\'' || c == ',' || c == '-' || c == '_' || c == ' ' || c == ':' || c == '#' ||
        c == '%' || c == '=' || c == '!' || (c >= '1' && c <= '9' && c != '3')) {
      ++i;
      continue;
    }
    bool matched = false;
    for (const auto& [from, to] : kMap) {
      if (ph.substr(i, from.size()) == from) {
        emit(to);
        i += from.size();
        matched = true;
        break;
      }
    }
    if (matched) continue;
    if (kConsonants.find(c) != std::string_view::npos) {
      const char up = static_cast<char>(c - 'a' + 'A');
      emit(std::string_view(&up, 1));
      ++i;
      continue;
    }
    return Status::InvalidArgument("unknown espeak-ng phoneme '" + std::string(1, c) + "' in '" +
                                   std::string(ph) + "'");
  }
  if (out.empty()) return Status::InvalidArgument("no phones in '" + std::string(ph) + "'");
  return out;
}

Result<std::string> cmu_pronunciation(const std::string& word) {
  auto ph = phonemes(word, "en-us");
  if (!ph.ok()) return ph.status();
  auto phones = arpabet_from_espeak(*ph);
  if (!phones.ok()) return phones.status().with_context("pronouncing '" + word + "'");
  return phones;
}

}  // namespace hri::speech
