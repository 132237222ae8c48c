-- The event log. One row per event; seq is the rowid, assigned gap-free by the writer.
-- id and hash are raw bytes (16 and 32); caused_by is a JSON array of seqs; payload is the
-- payload JSON exactly as hashed (personal fields already encrypted).
CREATE TABLE events (
  seq            INTEGER PRIMARY KEY,
  id             BLOB    NOT NULL UNIQUE,
  mode           TEXT    NOT NULL CHECK (mode IN ('live', 'simulated', 'replay')),
  type           TEXT    NOT NULL,
  schema_version INTEGER NOT NULL,
  source         TEXT    NOT NULL,
  session        TEXT    NOT NULL,
  user_id        TEXT,
  occurred_at    INTEGER NOT NULL,
  recorded_at    INTEGER NOT NULL,
  caused_by      TEXT    NOT NULL,
  payload        TEXT    NOT NULL,
  hash           BLOB    NOT NULL
);
CREATE INDEX events_by_type ON events (type, seq);
CREATE INDEX events_by_user ON events (user_id, seq) WHERE user_id IS NOT NULL;
CREATE INDEX events_by_time ON events (occurred_at);

CREATE TRIGGER events_no_update BEFORE UPDATE ON events
BEGIN SELECT RAISE(ABORT, 'events are append-only: UPDATE refused'); END;
CREATE TRIGGER events_no_delete BEFORE DELETE ON events
BEGIN SELECT RAISE(ABORT, 'events are append-only: DELETE refused'); END;
