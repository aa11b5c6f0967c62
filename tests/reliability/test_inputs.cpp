// Input readers on hostile text: what the fuzzer found (fuzz/corpus/regress_*) stays fixed, and
// the guard in front of toml++ 3.3 (non-ASCII only in comments and single-line string values)
// rejects what it must and accepts what it may. Under the ASan/UBSan build, reaching toml++'s
// __builtin_unreachable() here is a test failure.
#include <catch2/catch.hpp>

#include <string>

#include "engine/core/errors.hpp"
#include "testkit.hpp"

using namespace grainflow;

namespace {

std::string error_of(const std::string& toml, const std::vector<std::string>& overrides = {}) {
  try {
    parse_config(toml, "in.toml", overrides);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("inputs that made toml++ 3.3 reach unreachable code are rejected cleanly", "[inputs]") {
  // The fuzzer's finds (first byte = harness mode, dropped here), and upstream issues 190, 295.
  const std::string found[] = {
      "Yparticles.intruderconvecr\xc3\xadgravity]\nvector = [0.0, \"x\"]\n",
      "s = \"\"\"\\\n\xc2\xa7\"\"\"\n",
      "\xcc\xaa",
      "0r =9999999999999999999999999999999999999999999999999999999999999\"\xcd\x9a\\\"\"\\ar =\"*e\\\"\"\\a",
      "[Gb3les]\nt =0.0['\xef\xbb\xbbs",
      "[\"\xc3\xad\"]\n",
      "x = { \"\xc3\xad\" = 1 }\n",
      "x = \"a\"\xc3\xad\n",
      "x = true\xc3\xad\n",
  };
  for (const auto& text : found) {
    CAPTURE(text);
    const std::string e = error_of(text);
    CHECK(e.rfind("in.toml:", 0) == 0);
    CHECK(e.find("non-ASCII character") != std::string::npos);
  }
  CHECK(error_of("[simulation]\nsteps = 5\n", {"particles.layout=\xc3\xad"}).find("non-ASCII character") !=
        std::string::npos);
}

TEST_CASE("non-ASCII text is still accepted in comments and string values", "[inputs]") {
  const Config c = parse_config(
      "# r\xc3\xa9glage\n[particles]  # grains \xc2\xa7\nfile = \"b\xc3\xa9ton.csv\"\n[gravity]\nvector = [\n  0.0,\n  "
      "-1.0,\n]\n",
      "in.toml");
  CHECK(c.particles.file == "b\xc3\xa9ton.csv");
  CHECK(c.gravity[1] == -1.0);
  CHECK(error_of("[particles]\nlayout = 'r\xc3\xa9seau'\n").find("must be one of lattice, random") !=
        std::string::npos);
  // Positions are reported as file:line:column.
  CHECK(error_of("[particles]\ncount = 3\n\xc3\xad = 1\n") ==
        "in.toml:3:1: non-ASCII character outside a comment or a string value");
  CHECK(error_of("[particles]\nfile = \"\"\"b\xc3\xa9ton.csv\"\"\"\n") ==
        "in.toml:2:12: non-ASCII character in a multi-line string (use a single-line string)");
}

TEST_CASE("the particle generator refuses a box too wide to lay out", "[inputs]") {
  // Found by the fuzzer: the column count was converted to int without a range check.
  const Config c = parse_config("[particles]\ncount = 86\n[box]\nwidth = 4.6e69\ntop = true\n", "in.toml");
  try {
    make_particles(c);
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("in.toml: key 'box.width' = 4.6e+69: more than 1e8 grain spacings") == 0);
  }
}
