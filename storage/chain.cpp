#include "storage/chain.h"

#include <filesystem>
#include <map>

#include "storage/crypto.h"
#include "storage/events/event.h"
#include "storage/events/foundation_events.h"
#include "storage/migrations.h"
#include "storage/sqlite_util.h"

namespace hri {

namespace {

struct Meta {
  std::int64_t base_seq = 0;
  std::string base_hash;                    // raw
  std::map<std::string, std::string> keys;  // key id -> raw public key
};

Result<Meta> read_meta(sql::Db& db, const std::string& path) {
  Meta m;
  m.base_hash = crypto::genesis_hash();
  sql::Stmt st(db.get(), "SELECT key, value FROM log_meta");
  if (!st.ok()) return Status::Corruption(path + " is not an hri event log: " + st.prepare_error());
  while (st.step() == SQLITE_ROW) {
    std::string k = st.col_text(0), v = st.col_text(1);
    if (k == "chain_base_seq")
      m.base_seq = std::stoll(v);
    else if (k == "chain_base_hash") {
      auto h = crypto::from_hex(v);
      if (!h.ok() || h->size() != 32)
        return Status::Corruption(path + ": chain_base_hash is not a hash");
      m.base_hash = *h;
    } else if (k.rfind("public_key.", 0) == 0) {
      auto raw = crypto::from_hex(v);
      if (raw.ok() && raw->size() == 32) m.keys[k.substr(11)] = *raw;
    }
  }
  return m;
}

Result<sql::Db> open_log(const std::string& path) {
  if (!std::filesystem::exists(path)) return Status::NotFound("no log at " + path);
  auto db = sql::Db::open(path, true, false);
  if (!db.ok()) return db.status();
  auto v = schema_version(db->get());
  if (!v.ok()) return v.status().with_context(path);
  if (*v == 0) return Status::Corruption(path + " is not an hri event log");
  if (*v > builtin_migrations().back().version)
    return Status::NotSupported(path + " was written by a newer hri (schema " + std::to_string(*v) +
                                ")");
  return db;
}

}  // namespace

Result<VerifyReport> verify_log(const VerifyOptions& o) {
  auto dbr = open_log(o.path);
  if (!dbr.ok()) return dbr.status();
  sql::Db& db = *dbr;
  auto meta = read_meta(db, o.path);
  if (!meta.ok()) return meta.status();

  std::map<std::string, std::string> trusted = meta->keys;
  VerifyReport rep;
  if (o.public_key) {
    auto k = crypto::load_public_key(*o.public_key);
    if (!k.ok()) return k.status();
    trusted = {{crypto::key_id_of(*k), *k}};
    rep.key_id = crypto::key_id_of(*k);
  }

  auto fail = [&](std::int64_t seq, std::string why) -> Result<VerifyReport> {
    rep.ok = false;
    rep.bad_seq = seq;
    rep.problem = std::move(why);
    return rep;
  };

  {
    sql::Stmt t(db.get(),
                "SELECT count(*) FROM sqlite_master WHERE type='trigger' AND name IN "
                "('events_no_update','events_no_delete')");
    if (t.step() != SQLITE_ROW || t.col_int(0) != 2)
      return fail(
          0, "the append-only triggers on events are missing: the file was altered outside hri");
  }

  sql::Stmt st(db.get(), std::string("SELECT ") + sql::kEventColumns + " FROM events ORDER BY seq");
  if (!st.ok()) return Status::Corruption(o.path + ": " + st.prepare_error());

  std::string prev = meta->base_hash;
  std::int64_t expect = meta->base_seq + 1;
  Micros last_recorded = 0;
  std::int64_t last_signed = meta->base_seq;
  rep.first_seq = expect;
  int rc;
  while ((rc = st.step()) == SQLITE_ROW) {
    Event e;
    e.seq = st.col_int(0);
    if (e.seq != expect)
      return fail(expect, "seq " + std::to_string(expect) + " is missing (next stored seq is " +
                              std::to_string(e.seq) + ")");
    if (std::string bad = sql::read_envelope(st, &e); !bad.empty()) return fail(e.seq, bad);
    std::string caused = st.col_text(sql::kCausedByColumn);
    std::string payload = st.col_text(sql::kPayloadColumn);
    std::string stored_hash = st.col_blob(sql::kHashColumn);
    nlohmann::json pj;
    try {
      e.caused_by = nlohmann::json::parse(caused).get<std::vector<std::int64_t>>();
      pj = nlohmann::json::parse(payload);
    } catch (const nlohmann::json::exception& ex) {
      return fail(e.seq, std::string("caused_by or payload does not decode: ") + ex.what());
    }
    std::string h = crypto::sha256(prev, canonical_envelope(e, payload));
    if (h != stored_hash)
      return fail(
          e.seq,
          "hash mismatch: the event was altered, or an earlier one was (chain broken at seq " +
              std::to_string(e.seq) + ")");
    if (!pj.is_object()) return fail(e.seq, "payload is not a JSON object");
    if (e.recorded_at < last_recorded) return fail(e.seq, "recorded_at goes backwards");
    for (auto c : e.caused_by)
      if (c <= 0 || c >= e.seq)
        return fail(e.seq, "caused_by names seq " + std::to_string(c) + ", not an earlier event");
    if (e.type == kLogCheckpoint) {
      LogCheckpoint cp;
      auto head = pj.contains("head_seq") ? json_int(pj["head_seq"]) : std::nullopt;
      if (!head || !pj.value("head_hash", nlohmann::json()).is_string() ||
          !pj.value("signature", nlohmann::json()).is_string() ||
          !pj.value("key_id", nlohmann::json()).is_string())
        return fail(e.seq, "log.checkpoint payload does not decode");
      cp.head_seq = *head;
      cp.head_hash = pj["head_hash"];
      cp.signature = pj["signature"];
      cp.key_id = pj["key_id"];
      if (cp.head_seq != e.seq - 1)
        return fail(e.seq, "checkpoint does not cover the event before it");
      if (cp.head_hash != crypto::to_hex(prev))
        return fail(e.seq, "checkpoint's head hash differs from the chain");
      auto k = trusted.find(cp.key_id);
      if (k == trusted.end()) {
        return fail(e.seq, o.public_key ? "checkpoint signed by key " + cp.key_id +
                                              ", not by the trusted key " + rep.key_id
                                        : "checkpoint signed by unknown key " + cp.key_id);
      }
      auto sig = crypto::from_hex(cp.signature);
      if (!sig.ok() ||
          !crypto::verify_signature(k->second, checkpoint_message(cp.head_seq, cp.head_hash), *sig))
        return fail(e.seq, "checkpoint signature does not verify with key " + cp.key_id);
      ++rep.checkpoints;
      last_signed = e.seq;
      if (rep.key_id.empty()) rep.key_id = cp.key_id;
    }
    last_recorded = e.recorded_at;
    prev = std::move(h);
    ++rep.events;
    rep.last_seq = e.seq;
    ++expect;
    if (o.progress && rep.events % 100000 == 0) o.progress(rep.events, e.seq);
  }
  if (rc != SQLITE_DONE) return sql::error_status(db.get(), rc, "reading " + o.path);
  rep.unsigned_tail = rep.last_seq > last_signed ? rep.last_seq - last_signed : 0;
  if (o.public_key && rep.events > 0 && rep.checkpoints == 0)
    return fail(0,
                "no checkpoint signed by the trusted key: the chain alone proves nothing against "
                "someone who recomputed it");
  rep.ok = true;
  return rep;
}

Result<std::int64_t> export_log(const ExportOptions& o) {
  namespace fs = std::filesystem;
  auto srcr = open_log(o.path);
  if (!srcr.ok()) return srcr.status();
  sql::Db& src = *srcr;
  if (fs::exists(o.out))
    return Status::InvalidArgument(o.out + " exists; export writes a new file");
  auto meta = read_meta(src, o.path);
  if (!meta.ok()) return meta.status();

  std::int64_t first = 0, last = 0;
  {
    sql::Stmt r(src.get(), "SELECT coalesce(min(seq),0), coalesce(max(seq),0) FROM events");
    if (r.step() == SQLITE_ROW) {
      first = r.col_int(0);
      last = r.col_int(1);
    }
  }
  std::int64_t from = o.from > 0 ? o.from : first;
  std::int64_t to = o.to > 0 ? std::min(o.to, last) : last;
  if (from < first || from > to)
    return Status::InvalidArgument("range " + std::to_string(from) + ".." + std::to_string(to) +
                                   " is outside the log's events " + std::to_string(first) + ".." +
                                   std::to_string(last));
  std::string base_hash = meta->base_hash;
  if (from > first) {
    sql::Stmt h(src.get(), "SELECT hash FROM events WHERE seq = ?");
    h.bind(1, from - 1);
    if (h.step() != SQLITE_ROW)
      return Status::Corruption("no event " + std::to_string(from - 1) + " to base the export on");
    base_hash = h.col_blob(0);
  }

  auto dstr = sql::Db::open(o.out, false, true);
  if (!dstr.ok()) return dstr.status();
  sql::Db& dst = *dstr;
  Status s = dst.exec("PRAGMA journal_mode=DELETE; PRAGMA synchronous=FULL;");
  if (!s.ok()) return s.with_context(o.out);
  auto v = migrate(dst.get(), builtin_migrations(), o.out);
  if (!v.ok()) return v.status();
  s = dst.exec("BEGIN");
  if (!s.ok()) return s;
  auto meta_put = [&](const std::string& k, const std::string& val) {
    sql::Stmt m(dst.get(), "INSERT INTO log_meta(key, value) VALUES (?, ?)");
    m.bind(1, k);
    m.bind(2, val);
    return m.step() == SQLITE_DONE;
  };
  bool ok = meta_put("chain_base_seq", std::to_string(from - 1)) &&
            meta_put("chain_base_hash", crypto::to_hex(base_hash)) &&
            meta_put("exported_from", fs::absolute(o.path).string()) &&
            meta_put("exported_range", std::to_string(from) + ".." + std::to_string(to)) &&
            meta_put("exported_at", std::to_string(now_micros()));
  for (const auto& [id, raw] : meta->keys)
    ok = ok && meta_put("public_key." + id, crypto::to_hex(raw));
  if (!ok) return sql::error_status(dst.get(), SQLITE_ERROR, "writing export metadata");

  const char* cols = sql::kEventColumns;
  sql::Stmt rd(src.get(), std::string("SELECT ") + cols +
                              " FROM events WHERE seq BETWEEN ? AND ? ORDER BY seq");
  rd.bind(1, from);
  rd.bind(2, to);
  sql::Stmt wr(dst.get(),
               std::string("INSERT INTO events(") + cols + ") VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)");
  std::int64_t n = 0, total = to - from + 1;
  int rc;
  while ((rc = rd.step()) == SQLITE_ROW) {
    wr.reset();
    for (int c = 0; c < 13; ++c)
      sqlite3_bind_value(wr.get(), c + 1, sqlite3_column_value(rd.get(), c));
    int w = wr.step();
    if (w != SQLITE_DONE) return sql::error_status(dst.get(), w, "writing " + o.out);
    ++n;
    if (o.progress && n % 100000 == 0) o.progress(n, total);
  }
  if (rc != SQLITE_DONE) return sql::error_status(src.get(), rc, "reading " + o.path);
  s = dst.exec("COMMIT");
  if (!s.ok()) return s.with_context(o.out);
  return n;
}

}  // namespace hri
