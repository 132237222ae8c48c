// Base64 (RFC 4648, standard alphabet, with padding) for perception's text formats: posture
// templates' edge maps and face templates. perception/ does not link hri_storage, whose
// storage/crypto.h has the same for the log. Pure; any thread.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace hri {

std::string base64_encode(const std::vector<std::uint8_t>& in);
// nullopt for text that is not padded base64.
std::optional<std::vector<std::uint8_t>> base64_decode(std::string_view s);

}  // namespace hri
