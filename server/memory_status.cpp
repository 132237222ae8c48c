#include "server/memory_status.h"

#include <malloc.h>
#include <sqlite3.h>

#include <cstdlib>
#include <fstream>
#include <string>

namespace hri {
namespace {
int arena_max = 0;  // set once by limit_malloc_arenas, before any thread starts
}  // namespace

void limit_malloc_arenas() {
  if (const char* env = std::getenv("MALLOC_ARENA_MAX")) {
    arena_max = std::atoi(env);
    return;
  }
  if (mallopt(M_ARENA_MAX, kMallocArenas) == 1) arena_max = kMallocArenas;
}

nlohmann::json memory_status_json(const EventLog& log) {
  nlohmann::json j = nlohmann::json::object();
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    const auto field = [&](const char* name, const char* key) {
      if (line.rfind(name, 0) == 0)
        j[key] = std::atol(line.c_str() + std::char_traits<char>::length(name));
    };
    field("VmRSS:", "rss_kb");
    field("RssAnon:", "rss_anon_kb");
    field("RssFile:", "rss_file_kb");
  }
  const struct mallinfo2 mi = mallinfo2();
  j["heap_in_use_bytes"] = mi.uordblks + mi.hblkhd;
  j["heap_free_bytes"] = mi.fordblks;
  j["heap_arena_bytes"] = mi.arena + mi.hblkhd;
  sqlite3_int64 cur = 0, high = 0;
  j["sqlite_memory_used_bytes"] = sqlite3_memory_used();
  j["sqlite_memory_highwater_bytes"] = sqlite3_memory_highwater(0);
  if (sqlite3_status64(SQLITE_STATUS_PAGECACHE_OVERFLOW, &cur, &high, 0) == SQLITE_OK)
    j["sqlite_pagecache_overflow_bytes"] = cur;
  const EventLog::Stats st = log.stats();
  j["sqlite_readers"] = st.readers;
  j["sqlite_writer_cache_bytes"] = st.writer_cache_bytes;
  j["sqlite_writer_cache_limit_bytes"] = EventLog::kWriterCacheKiB * 1024;
  j["sqlite_cache_limit_bytes"] = st.cache_limit_bytes;
  j["malloc_arena_max"] = arena_max;
  return j;
}

}  // namespace hri
