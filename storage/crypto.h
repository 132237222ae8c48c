// Thin wrappers over libcrypto (internal to hri_storage): SHA-256, Ed25519 signing keys,
// AES-256-GCM for personal fields, hex and base64.
#pragma once

#include <string>
#include <string_view>

#include "storage/events/status.h"

namespace hri::crypto {

inline constexpr size_t kHashSize = 32;

// Raw 32-byte SHA-256 of the concatenation a || b.
std::string sha256(std::string_view a, std::string_view b = {});
std::string to_hex(std::string_view bytes);
Result<std::string> from_hex(std::string_view hex);
std::string to_base64(std::string_view bytes);
Result<std::string> from_base64(std::string_view text);
std::string random_bytes(size_t n);

// The chain's fixed genesis: SHA-256("hri event log genesis v1").
const std::string& genesis_hash();

class SigningKey {
 public:
  // Loads a PEM private key, or creates one (file mode 0600, with `<path>.pub` beside it holding
  // the public key as 64 hex digits) when missing and `create` is set.
  static Result<SigningKey> load_or_create(const std::string& path, bool create);
  SigningKey(SigningKey&&) noexcept;
  SigningKey& operator=(SigningKey&&) noexcept;
  ~SigningKey();

  std::string sign(std::string_view message) const;              // raw 64-byte signature
  const std::string& public_key() const { return public_key_; }  // raw 32 bytes
  std::string key_id() const;  // first 16 hex of SHA-256(public key)

 private:
  SigningKey() = default;
  void* pkey_ = nullptr;  // EVP_PKEY*
  std::string public_key_;
};

std::string key_id_of(std::string_view public_key_raw);
// Verifies a raw 64-byte Ed25519 signature with a raw 32-byte public key.
bool verify_signature(std::string_view public_key_raw, std::string_view message,
                      std::string_view signature);
// Reads a public key given as 64 hex digits or a file holding them (or a PEM public key).
Result<std::string> load_public_key(const std::string& hex_or_path);

// AES-256-GCM: returns nonce(12) || ciphertext || tag(16). `aad` binds it to its context.
std::string seal(std::string_view key32, std::string_view plaintext, std::string_view aad);
Result<std::string> open(std::string_view key32, std::string_view sealed, std::string_view aad);

}  // namespace hri::crypto
