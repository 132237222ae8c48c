// libFuzzer target: arbitrary bytes as a posted event (or array of events). Parsing, envelope
// checks, schema validation and serialisation must answer with a Status, never crash, and the
// compact JSON writer must agree with nlohmann's dump() on every valid payload.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "storage/events/catalogue.h"
#include "storage/events/event.h"

namespace {

const hri::Catalogue& catalogue() {
  static const hri::Catalogue cat = [] {
    hri::Catalogue c = hri::Catalogue::builtin();
    if (!c.add_schema_dir(std::string(HRI_SOURCE_DIR) + "/tests/data/schemas").ok()) std::abort();
    return c;
  }();
  return cat;
}

void check_one(const nlohmann::json& j) {
  auto e = hri::event_from_json(j);
  if (!e.ok()) return;
  if (!hri::validate_envelope_text(*e).ok()) return;
  (void)catalogue().validate(*e);
  auto text = hri::dump_json(e->payload);
  if (!text) return;
  if (*text != e->payload.dump()) std::abort();  // the two writers disagree
  if (nlohmann::json::parse(*text) != e->payload) std::abort();
  (void)hri::canonical_envelope(*e, *text);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto j = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;
  if (j.is_array()) {
    for (const auto& item : j) check_one(item);
  } else {
    check_one(j);
  }
  return 0;
}
