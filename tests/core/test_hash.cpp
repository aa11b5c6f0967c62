// The one hash against the FNV-1a algorithm (Fowler, Noll, Vo: http://www.isthe.com/chongo/tech/comp/fnv/)
// and the atomic file writer. grainflow's offset basis is 1469598103934665603, the published
// 14695981039346656037 with its last digit lost in the first release; every reference state
// hash depends on it, so it stays (hash.hpp). Vectors for it from a reference implementation
// (Python: h = basis; for byte: h ^= byte; h = h * 1099511628211 mod 2^64):
//   "" -> 14650fb0739d0383, "a" -> 44bd8ad473cd9906, "foobar" -> 88fad7c0a8ff07f2,
// and with the published basis "a" -> af63dc4c8601ec8c, the published vector.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/core/atomic_file.hpp"
#include "engine/core/errors.hpp"
#include "engine/core/hash.hpp"

using namespace grainflow;

TEST_CASE("FNV-1a 64: published test vectors", "[core][unit]") {
  CHECK(fnv1a("", 0) == 0x14650fb0739d0383ull);
  CHECK(fnv1a("a", 1) == 0x44bd8ad473cd9906ull);
  CHECK(fnv1a("foobar", 6) == 0x88fad7c0a8ff07f2ull);
  Fnv1a standard(14695981039346656037ull);
  standard.byte('a');
  CHECK(standard.value() == 0xaf63dc4c8601ec8cull);
  // f64 mixes the bytes of the bit pattern in little-endian order.
  Fnv1a h;
  h.f64(1.0);  // 0x3ff0000000000000
  const unsigned char le[8] = {0, 0, 0, 0, 0, 0, 0xf0, 0x3f};
  CHECK(h.value() == fnv1a(le, 8));
}

TEST_CASE("atomic file: replaces the file, leaves no .tmp, reports a bad directory", "[core][unit]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "grainflow_test_atomic";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "a.txt").string();
  write_file_atomically(path, "first");
  write_file_atomically(path, "second");
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  CHECK(ss.str() == "second");
  CHECK_FALSE(fs::exists(path + ".tmp"));
  CHECK_THROWS_AS(write_file_atomically((dir / "missing" / "b.txt").string(), "x"), IoError);
  fs::remove_all(dir);
}
