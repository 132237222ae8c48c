#include "storage/crypto.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

namespace hri::crypto {

std::string sha256(std::string_view a, std::string_view b) {
  // One digest context per thread: the writer hashes every appended event.
  thread_local struct Ctx {
    EVP_MD_CTX* p = EVP_MD_CTX_new();
    ~Ctx() { EVP_MD_CTX_free(p); }
  } ctx;
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestInit_ex(ctx.p, EVP_sha256(), nullptr);
  EVP_DigestUpdate(ctx.p, a.data(), a.size());
  if (!b.empty()) EVP_DigestUpdate(ctx.p, b.data(), b.size());
  EVP_DigestFinal_ex(ctx.p, out, &len);
  return std::string(reinterpret_cast<char*>(out), len);
}

std::string to_hex(std::string_view bytes) {
  static const char* k = "0123456789abcdef";
  std::string out(bytes.size() * 2, '0');
  for (size_t i = 0; i < bytes.size(); ++i) {
    auto c = static_cast<unsigned char>(bytes[i]);
    out[2 * i] = k[c >> 4];
    out[2 * i + 1] = k[c & 15];
  }
  return out;
}

Result<std::string> from_hex(std::string_view hex) {
  if (hex.size() % 2) return Status::InvalidArgument("hex string of odd length");
  std::string out(hex.size() / 2, '\0');
  auto val = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  for (size_t i = 0; i < out.size(); ++i) {
    int hi = val(hex[2 * i]), lo = val(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return Status::InvalidArgument("not a hex string");
    out[i] = static_cast<char>(hi << 4 | lo);
  }
  return out;
}

std::string to_base64(std::string_view bytes) {
  std::string out(4 * ((bytes.size() + 2) / 3) + 1, '\0');
  int n = EVP_EncodeBlock(reinterpret_cast<unsigned char*>(out.data()),
                          reinterpret_cast<const unsigned char*>(bytes.data()),
                          static_cast<int>(bytes.size()));
  out.resize(n);
  return out;
}

Result<std::string> from_base64(std::string_view text) {
  if (text.size() % 4) return Status::Corruption("base64 text of bad length");
  std::string out(3 * text.size() / 4 + 1, '\0');
  int n = EVP_DecodeBlock(reinterpret_cast<unsigned char*>(out.data()),
                          reinterpret_cast<const unsigned char*>(text.data()),
                          static_cast<int>(text.size()));
  if (n < 0) return Status::Corruption("not base64");
  size_t pad = 0;
  if (!text.empty() && text.back() == '=') ++pad;
  if (text.size() > 1 && text[text.size() - 2] == '=') ++pad;
  out.resize(static_cast<size_t>(n) - pad);
  return out;
}

std::string random_bytes(size_t n) {
  std::string out(n, '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(out.data()), static_cast<int>(n)) != 1)
    throw std::runtime_error("RAND_bytes failed");
  return out;
}

const std::string& genesis_hash() {
  static const std::string g = sha256("hri event log genesis v1");
  return g;
}

Result<SigningKey> SigningKey::load_or_create(const std::string& path, bool create) {
  SigningKey key;
  EVP_PKEY* pkey = nullptr;
  if (FILE* f = std::fopen(path.c_str(), "rb")) {
    pkey = PEM_read_PrivateKey(f, nullptr, nullptr, nullptr);
    std::fclose(f);
    if (!pkey) return Status::Corruption("signing key " + path + " is not a PEM private key");
    if (EVP_PKEY_id(pkey) != EVP_PKEY_ED25519) {
      EVP_PKEY_free(pkey);
      return Status::Corruption("signing key " + path + " is not an Ed25519 key");
    }
  } else {
    if (!create) return Status::NotFound("no signing key at " + path);
    EVP_PKEY_CTX* ctx = EVP_PKEY_CTX_new_id(EVP_PKEY_ED25519, nullptr);
    if (!ctx || EVP_PKEY_keygen_init(ctx) <= 0 || EVP_PKEY_keygen(ctx, &pkey) <= 0) {
      EVP_PKEY_CTX_free(ctx);
      return Status::IoError("could not generate an Ed25519 key");
    }
    EVP_PKEY_CTX_free(ctx);
    int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
    FILE* out = fd >= 0 ? fdopen(fd, "wb") : nullptr;
    if (!out || !PEM_write_PrivateKey(out, pkey, nullptr, nullptr, 0, nullptr, nullptr)) {
      if (out) std::fclose(out);
      EVP_PKEY_free(pkey);
      return Status::IoError("could not write signing key " + path);
    }
    std::fclose(out);
  }
  key.pkey_ = pkey;
  unsigned char raw[32];
  size_t len = sizeof raw;
  EVP_PKEY_get_raw_public_key(pkey, raw, &len);
  key.public_key_.assign(reinterpret_cast<char*>(raw), len);
  // Keep the public half beside it for auditors (hri verify --key PATH.pub).
  std::string pub = path + ".pub";
  struct stat st;
  if (::stat(pub.c_str(), &st) != 0) {
    std::ofstream(pub) << to_hex(key.public_key_) << "\n";
  }
  return key;
}

SigningKey::SigningKey(SigningKey&& o) noexcept
    : pkey_(o.pkey_), public_key_(std::move(o.public_key_)) {
  o.pkey_ = nullptr;
}
SigningKey& SigningKey::operator=(SigningKey&& o) noexcept {
  if (this != &o) {
    if (pkey_) EVP_PKEY_free(static_cast<EVP_PKEY*>(pkey_));
    pkey_ = o.pkey_;
    o.pkey_ = nullptr;
    public_key_ = std::move(o.public_key_);
  }
  return *this;
}
SigningKey::~SigningKey() {
  if (pkey_) EVP_PKEY_free(static_cast<EVP_PKEY*>(pkey_));
}

std::string SigningKey::sign(std::string_view message) const {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  unsigned char sig[64];
  size_t len = sizeof sig;
  EVP_DigestSignInit(ctx, nullptr, nullptr, nullptr, static_cast<EVP_PKEY*>(pkey_));
  EVP_DigestSign(ctx, sig, &len, reinterpret_cast<const unsigned char*>(message.data()),
                 message.size());
  EVP_MD_CTX_free(ctx);
  return std::string(reinterpret_cast<char*>(sig), len);
}

std::string SigningKey::key_id() const { return key_id_of(public_key_); }

std::string key_id_of(std::string_view public_key_raw) {
  return to_hex(sha256(public_key_raw)).substr(0, 16);
}

bool verify_signature(std::string_view public_key_raw, std::string_view message,
                      std::string_view signature) {
  EVP_PKEY* pkey = EVP_PKEY_new_raw_public_key(
      EVP_PKEY_ED25519, nullptr, reinterpret_cast<const unsigned char*>(public_key_raw.data()),
      public_key_raw.size());
  if (!pkey) return false;
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  bool ok = EVP_DigestVerifyInit(ctx, nullptr, nullptr, nullptr, pkey) == 1 &&
            EVP_DigestVerify(
                ctx, reinterpret_cast<const unsigned char*>(signature.data()), signature.size(),
                reinterpret_cast<const unsigned char*>(message.data()), message.size()) == 1;
  EVP_MD_CTX_free(ctx);
  EVP_PKEY_free(pkey);
  return ok;
}

Result<std::string> load_public_key(const std::string& hex_or_path) {
  std::string text = hex_or_path;
  if (text.size() != 64) {
    std::ifstream in(hex_or_path);
    if (!in) return Status::NotFound("no public key file " + hex_or_path);
    std::stringstream ss;
    ss << in.rdbuf();
    text = ss.str();
    if (text.find("-----BEGIN") != std::string::npos) {
      FILE* f = std::fopen(hex_or_path.c_str(), "rb");
      EVP_PKEY* pkey = f ? PEM_read_PUBKEY(f, nullptr, nullptr, nullptr) : nullptr;
      if (f) std::fclose(f);
      if (!pkey) return Status::InvalidArgument(hex_or_path + " is not a PEM public key");
      unsigned char raw[32];
      size_t len = sizeof raw;
      bool ok = EVP_PKEY_get_raw_public_key(pkey, raw, &len) == 1;
      EVP_PKEY_free(pkey);
      if (!ok) return Status::InvalidArgument(hex_or_path + " is not an Ed25519 public key");
      return std::string(reinterpret_cast<char*>(raw), len);
    }
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ' || text.back() == '\r'))
      text.pop_back();
  }
  auto raw = from_hex(text);
  if (!raw.ok() || raw->size() != 32)
    return Status::InvalidArgument("public key must be 64 hex digits (an Ed25519 key): " +
                                   hex_or_path);
  return raw;
}

std::string seal(std::string_view key32, std::string_view plaintext, std::string_view aad) {
  std::string nonce = random_bytes(12);
  std::string out = nonce;
  out.resize(12 + plaintext.size() + 16);
  EVP_CIPHER_CTX* ctx = EVP_CIPHER_CTX_new();
  int len = 0;
  auto* o = reinterpret_cast<unsigned char*>(out.data());
  EVP_EncryptInit_ex(ctx, EVP_aes_256_gcm(), nullptr,
                     reinterpret_cast<const unsigned char*>(key32.data()),
                     reinterpret_cast<const unsigned char*>(nonce.data()));
  EVP_EncryptUpdate(ctx, nullptr, &len, reinterpret_cast<const unsigned char*>(aad.data()),
                    static_cast<int>(aad.size()));
  EVP_EncryptUpdate(ctx, o + 12, &len, reinterpret_cast<const unsigned char*>(plaintext.data()),
                    static_cast<int>(plaintext.size()));
  EVP_EncryptFinal_ex(ctx, o + 12 + len, &len);
  EVP_CIPHER_CTX_ctrl(ctx, EVP_CTRL_GCM_GET_TAG, 16, o + 12 + plaintext.size());
  EVP_CIPHER_CTX_free(ctx);
  return out;
}

Result<std::string> open(std::string_view key32, std::string_view sealed, std::string_view aad) {
  if (sealed.size() < 28) return Status::Corruption("sealed field too short");
  size_t n = sealed.size() - 28;
  std::string out(n, '\0');
  EVP_CIPHER_CTX* ctx = EVP_CIPHER_CTX_new();
  int len = 0;
  const auto* s = reinterpret_cast<const unsigned char*>(sealed.data());
  EVP_DecryptInit_ex(ctx, EVP_aes_256_gcm(), nullptr,
                     reinterpret_cast<const unsigned char*>(key32.data()), s);
  EVP_DecryptUpdate(ctx, nullptr, &len, reinterpret_cast<const unsigned char*>(aad.data()),
                    static_cast<int>(aad.size()));
  EVP_DecryptUpdate(ctx, reinterpret_cast<unsigned char*>(out.data()), &len, s + 12,
                    static_cast<int>(n));
  EVP_CIPHER_CTX_ctrl(ctx, EVP_CTRL_GCM_SET_TAG, 16, const_cast<unsigned char*>(s + 12 + n));
  int ok = EVP_DecryptFinal_ex(ctx, reinterpret_cast<unsigned char*>(out.data()) + len, &len);
  EVP_CIPHER_CTX_free(ctx);
  if (ok <= 0) return Status::Corruption("personal field does not decrypt (wrong key or altered)");
  return out;
}

}  // namespace hri::crypto
