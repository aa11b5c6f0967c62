// The command line (engine/app/cli): overrides in the order typed, both option forms, and the
// fuzzer's crash (a --set whose CLI11 parse order and results did not line up) now only an
// input error or a parse.
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

#include "engine/app/cli.hpp"
#include "engine/core/errors.hpp"

using namespace grainflow;

TEST_CASE("cli: overrides in the order typed, --opt V and --opt=V", "[app][unit]") {
  const Command c =
      parse_command_line({"run", "a.toml", "--set", "material.kn=5", "--threads", "2", "--set=parallel.threads=3"});
  REQUIRE(c.overrides.size() == 3);
  CHECK(c.overrides[0] == "material.kn=5");
  CHECK(c.overrides[1] == "parallel.threads=2");
  CHECK(c.overrides[2] == "parallel.threads=3");
  CHECK(c.origins[1] == "--threads 2");
  CHECK(c.target == "a.toml");
  const Command r = parse_command_line({"resume", "DIR", "--steps", "7", "--backend", "tbb"});
  CHECK(r.steps == 7);
  CHECK(r.overrides.at(0) == "parallel.backend=\"tbb\"");
  CHECK_THROWS_AS(parse_command_line({"resume", "DIR", "--integrator", "gear"}), InputError);  // not on resume
}

TEST_CASE("cli: the fuzzer's crash input is an input error or a parse, never a crash", "[app][unit]") {
  std::ifstream in(std::string(GRAINFLOW_SOURCE_DIR) + "/fuzz/corpus/cli_crash_regression", std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str().substr(1);  // the first byte picks the fuzzer's mode
  std::vector<std::string> args;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line) && args.size() < 64) args.push_back(line);
  REQUIRE(args.size() > 3);
  try {
    parse_command_line(args);
  } catch (const InputError&) {
  }
}
