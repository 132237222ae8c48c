#include "server/config.h"

#include <catch2/catch.hpp>
#include <fstream>

#include "server/eval.h"
#include "tests/test_util.h"

using namespace hri;

TEST_CASE("DefaultsAreTheDocumentedOnes", "[config]") {
  Config c;
  CHECK(c.db == "var/hri.db");
  CHECK(c.bind == "127.0.0.1");
  CHECK(c.port == 8080);
  CHECK(c.checkpoint_every == 10000);
  auto round = Config::from_json(c.to_json());
  REQUIRE(round.ok());
  CHECK(round->to_json() == c.to_json());
  CHECK(round->hash() == c.hash());
  CHECK(c.hash().size() == 64);
}

TEST_CASE("ConfigErrorsNameTheOption", "[config]") {
  auto r = Config::from_json({{"colour", "blue"}});
  CHECK(r.status().field() == "/colour");
  r = Config::from_json({{"port", "eighty"}});
  CHECK(r.status().field() == "/port");
  r = Config::from_json({{"port", 70000}});
  CHECK(r.status().field() == "/port");
  r = Config::from_json({{"max_batch", 0}});
  CHECK(r.status().field() == "/max_batch");
  r = Config::from_json(nlohmann::json::array());
  CHECK_FALSE(r.ok());
}

TEST_CASE("ConfigFileOverridesDefaultsAndChangesTheHash", "[config]") {
  test::TempDir dir;
  std::ofstream(dir.file("c.json")) << R"({"port": 9000, "db": "/tmp/x.db"})";
  auto c = Config::from_file(dir.file("c.json"));
  REQUIRE(c.ok());
  CHECK(c->port == 9000);
  CHECK(c->db == "/tmp/x.db");
  CHECK(c->bind == "127.0.0.1");
  CHECK(c->hash() != Config().hash());
  std::ofstream(dir.file("bad.json")) << "{port: 1";
  auto bad = Config::from_file(dir.file("bad.json"));
  CHECK_THAT(bad.status().message(), Catch::Contains("not JSON"));
  CHECK(Config::from_file(dir.file("none.json")).status().code() == Status::Code::kNotFound);
}

TEST_CASE("EvalSummaryLineFollowsTheConvention", "[eval]") {
  CHECK(eval_summary_line("skin", {{"accuracy", "0.953"}, {"n", "1200/1260"}}) ==
        "skin: accuracy=0.953 n=1200/1260");
  CHECK(eval_summary_line("x", {{"split", "seeded 70/30"}}) == "x: split=\"seeded 70/30\"");
  CHECK(run_eval_command({}) == 2);
  CHECK(run_eval_command({"no-such-task"}) == 2);
  CHECK(run_eval_command({"list"}) == 0);
}
