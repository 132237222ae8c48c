-- Tables outside the hash chain.

-- Key/value facts about this log: signing public key, chain base of an export.
CREATE TABLE log_meta (
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL
);

-- Bytes that failed to parse or validate, kept with the reason (nothing is dropped silently).
CREATE TABLE quarantine (
  id          INTEGER PRIMARY KEY,
  received_at INTEGER NOT NULL,
  source      TEXT    NOT NULL,
  reason      TEXT    NOT NULL,
  raw         BLOB    NOT NULL
);

-- Personal-data keys, one per subject (a person, or an unidentified session). Deleting a row is
-- erasure: the ciphertext in events stays and verifies, but can no longer be read.
CREATE TABLE subject_keys (
  subject    TEXT PRIMARY KEY,
  key        BLOB    NOT NULL,
  created_at INTEGER NOT NULL
);

-- Reducer checkpoints: derivable state, saved so a restart resumes instead of replaying.
CREATE TABLE reducer_checkpoints (
  name       TEXT PRIMARY KEY,
  version    INTEGER NOT NULL,
  last_seq   INTEGER NOT NULL,
  state      TEXT    NOT NULL,
  updated_at INTEGER NOT NULL
);
