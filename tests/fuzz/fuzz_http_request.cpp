// libFuzzer target shaped like Beast's test/fuzz/http_request.cpp, one level up: the bytes are
// split into method, target and body, and answered by the API's router over a real log on a
// temporary file. Every request must get exactly one reply with a JSON error or success body;
// nothing may crash or hang.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <future>

#include "api/api_server.h"
#include "api/routes.h"
#include "storage/event_log.h"

namespace {

struct World {
  World() {
    dir = std::filesystem::temp_directory_path() / ("hri-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    catalogue = hri::Catalogue::builtin();
    if (!catalogue.add_schema_dir(std::string(HRI_SOURCE_DIR) + "/tests/data/schemas").ok())
      std::abort();
    hri::LogOptions o;
    o.path = (dir / "fuzz.db").string();
    o.checkpoint_every = 0;
    auto l = hri::EventLog::open(o, catalogue);
    if (!l.ok()) std::abort();
    log = std::move(l.value());
    hri::ApiOptions a;
    a.web_root = std::string(HRI_SOURCE_DIR) + "/web";
    a.max_batch = 50;
    router =
        std::make_unique<hri::api::Router>(a, *log, nullptr, [](std::function<void()> w) { w(); });
  }
  std::filesystem::path dir;
  hri::Catalogue catalogue;
  std::unique_ptr<hri::EventLog> log;
  std::unique_ptr<hri::api::Router> router;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static World world;
  // "METHOD TARGET\nBODY"
  std::string in(reinterpret_cast<const char*>(data), size);
  auto sp = in.find(' ');
  auto nl = in.find('\n');
  if (sp == std::string::npos || nl == std::string::npos || sp > nl) return 0;
  hri::api::Request r;
  r.method = in.substr(0, sp);
  r.target = in.substr(sp + 1, nl - sp - 1);
  r.body = in.substr(nl + 1);
  r.peer = "fuzz:0";
  if (hri::api::Router::is_stream_path(hri::api::parse_target(r.target).ok()
                                           ? hri::api::parse_target(r.target)->path
                                           : std::string())) {
    (void)world.router->stream_options(r.target);
    return 0;
  }
  auto p = std::make_shared<std::promise<hri::api::Reply>>();
  auto f = p->get_future();
  auto calls = std::make_shared<int>(0);
  world.router->handle(std::move(r), [p, calls](hri::api::Reply reply) {
    if (++*calls > 1) std::abort();  // exactly one reply
    p->set_value(std::move(reply));
  });
  if (f.wait_for(std::chrono::seconds(30)) != std::future_status::ready) std::abort();
  hri::api::Reply reply = f.get();
  if (reply.status < 200 || reply.status > 599) std::abort();
  if (reply.content_type == "application/json") {
    auto j = nlohmann::json::parse(reply.body, nullptr, false);
    if (j.is_discarded()) std::abort();
    if (reply.status >= 400 && !j.contains("error")) std::abort();
  }
  return 0;
}
