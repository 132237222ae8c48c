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
nlohmann::json memory_status_json(const EventLog& log);

}  // namespace hri
