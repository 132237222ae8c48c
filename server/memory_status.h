// Where the server's memory goes (issue 12 "CPU and memory of the server over a 10-minute run"):
// /api/v1/health `memory`, read by bench_loop's soak. Process-wide figures only; each is cheap
// (one /proc read, glibc's mallinfo2, SQLite's global counters).
#pragma once

#include <nlohmann/json.hpp>

#include "storage/event_log.h"

namespace hri {

// {"rss_kb", "rss_anon_kb", "rss_file_kb",   VmRSS / RssAnon / RssFile of /proc/self/status
//  "heap_in_use_bytes",                       glibc mallinfo2 uordblks + hblkhd: what the
//                                             program holds (small chunks + mmapped blocks)
//  "heap_free_bytes",                         fordblks: free chunks glibc keeps (fragmentation)
//  "heap_arena_bytes",                        arena: sbrk'd and mmapped arena bytes
//  "sqlite_memory_used_bytes",                sqlite3_memory_used(): every connection's caches,
//  "sqlite_memory_highwater_bytes",           statements and schemas; its high-water mark
//  "sqlite_pagecache_overflow_bytes",         SQLITE_STATUS_PAGECACHE_OVERFLOW (page cache from
//                                             the heap: all of it, without a static page cache)
//  "sqlite_readers", "sqlite_cache_limit_bytes",  the log's read connections, and the bound of
//                                             every open connection's page cache (cache_size)
//  "sqlite_writer_cache_bytes",               the write connection's page cache (it keeps the
//  "sqlite_writer_cache_limit_bytes"}         pages it wrote: it grows with the log to its bound)
//  "malloc_arena_max"}                      the arena limit in force (limit_malloc_arenas), 0
//                                             when glibc's default (8 per core) applies
nlohmann::json memory_status_json(const EventLog& log);

// glibc gives each thread that allocates concurrently its own arena, up to 8 per core, and
// each arena keeps its own free chunks: with the server's many threads (perception, speech,
// reducers, HTTP) those chunks grew without bound. `bench_loop --soak 7200 --only-soak`, two
// runs side by side (2026-12-25): default RSS 228.8 MB at 1191 s, 238.3 at the end, second-half
// slope +0.122 MB/min (all of it glibc's free chunks, 24.7 MB at the end): GROWTH;
// MALLOC_ARENA_MAX=2 228.8 -> 229.9 MB, +0.008 MB/min (free chunks 15.6 MB): PLATEAU; CPU 40 %
// of a core in both. So serve limits the arenas to kMallocArenas, before it starts a thread,
// unless MALLOC_ARENA_MAX is set in the environment (which glibc then applies itself).
constexpr int kMallocArenas = 2;
void limit_malloc_arenas();

}  // namespace hri
