// The particle CSV reader accepts what spreadsheets and editors write (issue 14): a UTF-8 byte
// order mark, CRLF line ends, '#' comment lines (before the header too), blank trailing lines;
// and names the header line in its errors.
#include <catch2/catch.hpp>

#include "engine/core/errors.hpp"
#include "engine/io/setup.hpp"

using namespace grainflow;

TEST_CASE("particle CSV: BOM, comments, CRLF and blank lines load", "[io][unit]") {
  const std::string text =
      "\xEF\xBB\xBF# exported from a spreadsheet\r\n# units: mean radii\r\nx,y,radius,vx\r\n3,3,1,0.5\r\n"
      "# a comment between rows\r\n6,3,1,-0.5\r\n\r\n\r\n";
  const Particles<2> p = read_particle_csv_text(text, "bed.csv", 1.0);
  REQUIRE(p.size() == 2);
  CHECK(p.x[0].x() == 3.0);
  CHECK(p.x[1].x() == 6.0);
  CHECK(p.v[0].x() == 0.5);
  CHECK(p.v[1].x() == -0.5);
  CHECK(p.radius[1] == 1.0);
}

TEST_CASE("particle CSV: a missing column names the header's line", "[io][unit]") {
  try {
    read_particle_csv_text("# comment\nx,y,r\n3,3,1\n", "bed.csv", 1.0);
    FAIL("accepted a header without radius");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()) == "bed.csv:2: header lacks column 'radius'");
  }
}
