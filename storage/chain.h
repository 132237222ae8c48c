// Verification and export of a log (for auditors): recompute the hash chain, check the signed
// checkpoints and the log's invariants; copy a seq range to a self-contained file that verify
// accepts on another machine.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "storage/events/status.h"

namespace hri {

struct VerifyOptions {
  std::string path;  // the SQLite log (or an export)
  std::optional<std::string>
      public_key;  // trusted Ed25519 public key: PEM file path or 64 hex digits
  // Called every ~100k events with (events checked, last seq) for a progress line.
  std::function<void(std::int64_t, std::int64_t)> progress;
};

struct VerifyReport {
  bool ok = false;
  std::int64_t events = 0;  // events checked
  std::int64_t first_seq = 0, last_seq = 0;
  std::int64_t checkpoints = 0;    // signed checkpoints that verified
  std::int64_t unsigned_tail = 0;  // events after the last verified checkpoint
  std::int64_t bad_seq = 0;        // first failing seq (0 when ok, or a file-level failure)
  std::string problem;             // what failed, for a person
  std::string key_id;              // key the checkpoints were checked with
};

// Reads the whole log once. A file-level failure (not a log, unreadable) comes back as Status;
// a chain or invariant failure comes back in the report with ok = false.
Result<VerifyReport> verify_log(const VerifyOptions& options);

struct ExportOptions {
  std::string path;                                          // source log
  std::string out;                                           // destination file (must not exist)
  std::int64_t from = 0;                                     // first seq (0: the first)
  std::int64_t to = 0;                                       // last seq (0: the last)
  std::function<void(std::int64_t, std::int64_t)> progress;  // (copied, total)
};

// Copies [from, to] with seqs, hashes and the hash of the event before `from` (the chain base),
// plus the public key, into a new SQLite file with the same schema. Personal-data keys are not
// exported. Returns the number of events copied.
Result<std::int64_t> export_log(const ExportOptions& options);

}  // namespace hri
