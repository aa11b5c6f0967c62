// Reads the TOML configuration into Config. Every key is looked up through Reader, which
// records what it consumed; whatever is left over is reported as an unknown key.
#include "engine/io/config.hpp"

#include <sys/stat.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "engine/core/errors.hpp"
#include "engine/core/suggest.hpp"

namespace grainflow {
namespace {

constexpr long max_threads = 1024;
constexpr long max_convection_bins = 4096;
// The largest configuration file read (a real one is a few KiB; /dev/zero is not one).
constexpr std::uintmax_t max_config_bytes = 16u << 20;

// Choice tables from the registries (name, value).
template <std::size_t N>
std::array<std::pair<const char*, std::string>, N> string_choices(const std::array<const char*, N>& names) {
  std::array<std::pair<const char*, std::string>, N> out;
  for (std::size_t k = 0; k < N; ++k) out[k] = {names[k], std::string(names[k])};
  return out;
}
std::array<std::pair<const char*, IntegratorKind>, integrators.size()> integrator_choices() {
  std::array<std::pair<const char*, IntegratorKind>, integrators.size()> out;
  for (std::size_t k = 0; k < integrators.size(); ++k) out[k] = {integrators[k].name, integrators[k].kind};
  return out;
}
std::array<std::pair<const char*, LawKind>, laws.size()> law_choices() {
  std::array<std::pair<const char*, LawKind>, laws.size()> out;
  for (std::size_t k = 0; k < laws.size(); ++k) out[k] = {laws[k].name, laws[k].kind};
  return out;
}

template <class E, std::size_t N>
std::array<std::pair<const char*, E>, N> enum_choices(const std::array<const char*, N>& names) {
  std::array<std::pair<const char*, E>, N> out;
  for (std::size_t k = 0; k < N; ++k) out[k] = {names[k], static_cast<E>(k)};
  return out;
}

std::string show(const toml::node& n) {
  std::ostringstream os;
  if (auto s = n.as_string())
    os << '"' << s->get() << '"';
  else if (n.is_table())
    os << "(a table)";
  else if (auto a = n.as_array()) {
    os << '[';
    for (std::size_t k = 0; k < a->size() && k < 8; ++k) os << (k ? ", " : "") << show(*a->get(k));
    os << (a->size() > 8 ? ", ...]" : "]");
  } else if (auto i = n.as_integer())
    os << i->get();
  else if (auto f = n.as_floating_point())
    os << f->get();
  else if (auto b = n.as_boolean())
    os << (b->get() ? "true" : "false");
  else
    os << "(a date/time)";
  return os.str();
}

class Reader {
 public:
  // origins: "section.key" -> what the user typed to set it (an override), for the messages.
  Reader(toml::table& root, std::string source, std::map<std::string, std::string> origins)
      : root_(root), source_(std::move(source)), origins_(std::move(origins)) {}

  // Where a key's value came from: the --set (or option) that gave it, else the file.
  std::string where(const std::string& key) const {
    const auto it = origins_.find(key);
    return it != origins_.end() ? it->second : source_;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& value, const std::string& why) const {
    throw InputError(where(key) + ": key '" + key + "' = " + value + ": " + why);
  }

  // section may be nested: "walls.bottom" is the table [walls.bottom].
  const toml::node* find(const std::string& section, const std::string& key) {
    used_.insert(section + "." + key);
    const toml::table* t = &root_;
    std::string path;
    std::size_t at = 0;
    while (true) {
      const auto dot = section.find('.', at);
      const std::string part = section.substr(at, dot == std::string::npos ? std::string::npos : dot - at);
      path += (path.empty() ? "" : ".") + part;
      auto* sec = t->get(part);
      if (!sec) return nullptr;
      t = sec->as_table();
      if (!t) fail(path, show(*sec), "must be a table [" + path + "]");
      if (dot == std::string::npos) break;
      at = dot + 1;
    }
    return t->get(key);
  }

  double number(const std::string& s, const std::string& k, double def) {
    const auto* n = find(s, k);
    if (!n) return def;
    double v;
    if (auto f = n->as_floating_point())
      v = f->get();
    else if (auto i = n->as_integer())
      v = static_cast<double>(i->get());
    else
      fail(s + "." + k, show(*n), "must be a number");
    if (!std::isfinite(v)) fail(s + "." + k, show(*n), "must be finite");
    return v;
  }
  long integer(const std::string& s, const std::string& k, long def) {
    const auto* n = find(s, k);
    if (!n) return def;
    if (auto i = n->as_integer()) return static_cast<long>(i->get());
    fail(s + "." + k, show(*n), "must be an integer");
  }
  // An integer in [lo, hi], checked on the 64-bit value before any narrowing.
  long integer_in(const std::string& s, const std::string& k, long def, long lo, long hi) {
    const long v = integer(s, k, def);
    if (v < lo || v > hi)
      fail(s + "." + k, std::to_string(v), "must be in " + std::to_string(lo) + ".." + std::to_string(hi));
    return v;
  }
  bool boolean(const std::string& s, const std::string& k, bool def) {
    const auto* n = find(s, k);
    if (!n) return def;
    if (auto b = n->as_boolean()) return b->get();
    fail(s + "." + k, show(*n), "must be true or false");
  }
  std::string string(const std::string& s, const std::string& k, const std::string& def) {
    const auto* n = find(s, k);
    if (!n) return def;
    if (auto str = n->as_string()) return str->get();
    fail(s + "." + k, show(*n), "must be a string");
  }
  template <class E, std::size_t N>
  E choice(const std::string& s, const std::string& k, E def, const std::array<std::pair<const char*, E>, N>& names) {
    const auto* n = find(s, k);
    if (!n) return def;
    std::string all;
    if (auto str = n->as_string()) {
      for (auto& [name, e] : names)
        if (str->get() == name) return e;
    }
    for (auto& [name, e] : names) all += std::string(all.empty() ? "" : ", ") + name;
    fail(s + "." + k, show(*n), "must be one of " + all);
  }
  // An array of n numbers (n = 2 or 3) into the first n components of def.
  std::array<double, 3> vecn(const std::string& s, const std::string& k, std::array<double, 3> def, std::size_t n,
                             const std::string& why) {
    const auto* node = find(s, k);
    if (!node) return def;
    auto* a = node->as_array();
    const std::string need = "must be an array of " + std::to_string(n) + " numbers" + why;
    if (!a || a->size() != n) fail(s + "." + k, show(*node), need);
    std::array<double, 3> out{};
    for (std::size_t i = 0; i < n; ++i) {
      const auto& e = *a->get(i);
      if (auto f = e.as_floating_point())
        out[i] = f->get();
      else if (auto in = e.as_integer())
        out[i] = static_cast<double>(in->get());
      else
        fail(s + "." + k, show(*node), need);
      if (!std::isfinite(out[i])) fail(s + "." + k, show(*node), "must be finite");
    }
    return out;
  }

  void reject_unknown() const {
    for (auto& [sec, node] : root_) {
      const std::string s(sec.str());
      auto* t = node.as_table();
      if (!t) fail(s, show(node), "unknown top-level key (expected a [section])");
      bool known_section = false;
      for (auto& u : used_)
        if (u.rfind(s + ".", 0) == 0) known_section = true;
      if (!known_section) {
        std::string origin = source_;
        for (auto& [key, o] : origins_)
          if (key.rfind(s + ".", 0) == 0) origin = o;
        throw InputError(origin + ": unknown section [" + s + "]");
      }
      reject_unknown_in(s, *t);
    }
  }
  // The keys of table t (the section named s) and its sub-sections ([walls.bottom],
  // [pairs.grain.steel]): each one read, else an error naming it.
  void reject_unknown_in(const std::string& s, const toml::table& t) const {
    for (auto& [key, val] : t) {
      const std::string full = s + "." + std::string(key.str());
      if (auto* sub = val.as_table()) {
        bool known = false;
        for (const auto& u : used_)
          if (u.rfind(full + ".", 0) == 0) known = true;
        if (!known) {
          std::vector<std::string> sections;
          for (const char* w : wall_section_names) sections.push_back(std::string("walls.") + w);
          throw InputError(source_ + ": unknown section [" + full + "]" + did_you_mean(full, sections));
        }
        reject_unknown_in(full, *sub);
        continue;
      }
      if (!used_.count(full)) {
        std::vector<std::string> known;
        for (const auto& u : used_)
          if (u.rfind(s + ".", 0) == 0) known.push_back(u);
        fail(full, show(val), "unknown key" + did_you_mean(full, known));
      }
    }
  }

 private:
  toml::table& root_;
  std::string source_;
  std::map<std::string, std::string> origins_;
  std::set<std::string> used_;
};

// Checks with the key and value in the message.
struct Check {
  const Reader& r;
  void positive(const char* key, double v) const {
    if (!(v > 0)) r.fail(key, fmt(v), "must be > 0");
  }
  void non_negative(const char* key, double v) const {
    if (!(v >= 0)) r.fail(key, fmt(v), "must be >= 0");
  }
  void below(const char* key, double v, double hi) const {
    if (!(v < hi)) r.fail(key, fmt(v), "must be < " + fmt(hi));
  }
  static std::string fmt(double v) {  // shortest text that reads back as v: -0.1, not -0.10000000000000001
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
  }
};

// toml++ 3.3 (Debian 12) reaches __builtin_unreachable() when it asks whether some non-ASCII
// characters (U+00A1..U+0499, U+FC26..U+FEFE) are whitespace, which it does outside strings,
// in quoted keys and after a line-ending backslash (upstream issues 190, 295). TOML allows
// non-ASCII only in comments and strings, and no grainflow key is non-ASCII, so before parsing
// we accept it only in comments and single-line string values, and reject it elsewhere.
void reject_unsafe_non_ascii(const std::string& text, const std::string& source) {
  enum { normal, comment, basic, literal, ml_basic, ml_literal } state = normal;
  bool value = false;  // after '=' on this line: a string here is a value, not a key
  int braces = 0;      // inside an inline table, keys follow '{' and ','
  int brackets = 0;    // inside an array value (which may span lines)
  char last = 0;       // the last non-blank character on this line outside strings (0: none)
  bool bare = false;   // inside a bare value (number, boolean, date), which toml++ scans to a terminator
  long line = 1, col = 0;
  for (std::size_t k = 0; k < text.size(); ++k) {
    const char ch = text[k];
    ++col;
    if (ch == '\n') {
      ++line;
      col = 0;
      if (state == comment || state == basic || state == literal) state = normal;
      if (state == normal) value = brackets > 0 && braces == 0;
      last = 0;
      bare = false;
      continue;
    }
    const bool high = static_cast<unsigned char>(ch) >= 0x80;
    auto starts = [&](const char* three) { return text.compare(k, 3, three) == 0; };
    switch (state) {
      case normal: {
        if (high)
          throw InputError(source + ":" + std::to_string(line) + ":" + std::to_string(col) +
                           ": non-ASCII character outside a comment or a string value");
        // A quote opens a string only where TOML has one: toml++ scans a bare value such as
        // 1"x" or 0.0['x' up to a terminator, so no string starts inside it.
        const bool blank = ch == ' ' || ch == '\t' || ch == '\r';
        if (bare) {
          if (!(blank || ch == ']' || ch == '}' || ch == ',' || ch == '#')) {
            last = ch;
            break;
          }
          bare = false;
        }
        const bool value_start = value && (last == '=' || last == '[' || last == ',');
        const bool string_here = last == 0 || last == '=' || last == '[' || last == ',' || last == '{' || last == '.';
        if (!blank) last = ch;
        if (ch == '#')
          state = comment;
        else if ((ch == '"' || ch == '\'') && !string_here)
          break;
        else if (ch == '=')
          value = true;
        else if (ch == '{')
          ++braces, value = false;
        else if (ch == '}')
          braces -= braces > 0;
        else if (ch == '[' && value)
          ++brackets;
        else if (ch == ']' && brackets > 0)
          --brackets;
        else if (ch == ',' && braces > 0)
          value = false;
        else if (starts("\"\"\""))
          state = ml_basic, k += 2, col += 2;
        else if (starts("'''"))
          state = ml_literal, k += 2, col += 2;
        else if (ch == '"')
          state = basic;
        else if (ch == '\'')
          state = literal;
        else if (value_start && !blank && ch != '[' && ch != ']')
          bare = true;
        break;
      }
      case comment:
        break;
      case basic:
      case literal:
        if (high && !value)
          throw InputError(source + ":" + std::to_string(line) + ":" + std::to_string(col) +
                           ": non-ASCII character in a quoted key");
        if (state == basic && ch == '\\' && k + 1 < text.size() && text[k + 1] != '\n')
          ++k, ++col;  // escaped
        else if ((state == basic && ch == '"') || (state == literal && ch == '\''))
          state = normal, last = ch;
        break;
      case ml_basic:
      case ml_literal:
        if (high)
          throw InputError(source + ":" + std::to_string(line) + ":" + std::to_string(col) +
                           ": non-ASCII character in a multi-line string (use a single-line string)");
        if (state == ml_basic && ch == '\\' && k + 1 < text.size() && text[k + 1] != '\n')
          ++k, ++col;
        else if ((state == ml_basic && starts("\"\"\"")) || (state == ml_literal && starts("'''")))
          state = normal, last = ch, k += 2, col += 2;
        break;
    }
  }
}

// Returns "section.key" of the item.
std::string apply_override(toml::table& root, const std::string& item, const std::string& source,
                           const std::string& origin) {
  const auto eq = item.find('=');
  const auto dot = eq == std::string::npos ? item.find('.') : item.rfind('.', eq);  // walls.bottom.friction=0
  if (eq == std::string::npos || dot == std::string::npos || dot > eq)
    throw InputError("--set '" + item + "': expected section.key=value");
  const std::string section = item.substr(0, dot), key = item.substr(dot + 1, eq - dot - 1),
                    value = item.substr(eq + 1);
  if (section.empty() || key.empty()) throw InputError("--set '" + item + "': expected section.key=value");
  toml::table parsed;
  reject_unsafe_non_ascii("v = " + value, "--set '" + item + "'");
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    parsed = toml::table{{"v", value}};  // a bare word is a string
  }
  toml::table* table = &root;  // walk (and make) the nested section
  std::size_t at = 0;
  while (true) {
    const auto d = section.find('.', at);
    const std::string part = section.substr(at, d == std::string::npos ? std::string::npos : d - at);
    auto* sec = table->get(part);
    if (!sec) {
      table->insert(part, toml::table{});
      sec = table->get(part);
    }
    if (!sec->is_table()) throw InputError(origin + ": '" + section + "' is not a section (in " + source + ")");
    table = sec->as_table();
    if (d == std::string::npos) break;
    at = d + 1;
  }
  table->insert_or_assign(key, *parsed.get("v"));
  return section + "." + key;
}

}  // namespace

// A wall's index by its section name (bottom, top, ...), or -1.
int wall_index(const std::string& name) {
  for (std::size_t w = 0; w < wall_section_names.size(); ++w)
    if (name == wall_section_names[w]) return static_cast<int>(w);
  return -1;
}

// Several materials: material.name, material.mixing, [materials.NAME] (the law's keys,
// defaulting to [material]'s, and density), [pairs.A.B] (a pair of two materials: the law's
// keys, defaulting to the mixing rule's), [pairs.A.walls] and [pairs.A.bottom] ... (material
// A's grains against the walls, defaulting to [walls.bottom] / [walls]).
template <class ReadLaw, class ReadLawAs>
void read_materials(const toml::table& root, Reader& r, Config& c, ReadLaw& read_law, ReadLawAs& read_law_as) {
  MaterialConfig& mc = c.material;
  const bool three_d = c.simulation.dimension == 3;
  auto check_name = [&](const std::string& key, const std::string& name, const std::string& shown) {
    const bool ok = !name.empty() && std::all_of(name.begin(), name.end(), [](char ch) {
      return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_';
    });
    if (!ok) r.fail(key, shown, "a material name is letters, digits and '_'");
    if (name == "walls" || wall_index(name) >= 0)
      r.fail(key, shown, "is a wall's name (walls, bottom, top, left, right, back, front): pick another");
  };
  mc.name = r.string("material", "name", mc.name);
  check_name("material.name", mc.name, "\"" + mc.name + "\"");
  mc.mixing = r.choice("material", "mixing", mc.mixing, enum_choices<MixingRule>(mixing_names));
  mc.lever_arm = r.choice("material", "lever_arm", mc.lever_arm, enum_choices<LeverArm>(lever_arm_names));
  auto known = [&]() {
    std::vector<std::string> k;
    for (int m = 0; m < mc.count(); ++m) k.push_back(mc.name_of(m));
    return k;
  };
  if (const toml::node* ms = root.get("materials")) {
    if (!ms->is_table()) r.fail("materials", show(*ms), "must be a table: [materials.NAME] sections");
    for (const auto& [key, node] : *ms->as_table()) {
      const std::string name(key.str()), sec = "materials." + name;
      if (!node.is_table()) r.fail(sec, show(node), "must be a table [" + sec + "] (a material's parameters)");
      check_name(sec, name, "[" + sec + "]");
      if (mc.find(name) >= 0)
        r.fail(sec, "[" + sec + "]", "names [material] too (material.name = \"" + mc.name + "\"): pick another name");
      if (mc.count() >= max_materials)
        r.fail(sec, "[" + sec + "]", "more than " + std::to_string(max_materials) + " materials");
      if (const toml::node* l = node.as_table()->get("law"))
        r.fail(sec + ".law", show(*l),
               "every grain contact has the law material.law; a material sets the law's parameters only");
      Material m;
      m.name = name;
      m.params = read_law(sec.c_str(), mc.grain);
      m.density = r.number(sec, "density", 0.0);
      if (r.find(sec, "density") && !(m.density > 0)) r.fail(sec + ".density", Check::fmt(m.density), "must be > 0");
      mc.extra.push_back(m);
    }
  }
  if (const toml::node* ps = root.get("pairs")) {
    if (!ps->is_table()) r.fail("pairs", show(*ps), "must be a table: [pairs.A.B] sections");
    for (const auto& [akey, anode] : *ps->as_table()) {
      const std::string a(akey.str());
      const int ia = mc.find(a);
      if (ia < 0 || !anode.is_table())
        r.fail("pairs." + a, "[pairs." + a + "]",
               "no such material" + did_you_mean(a, known()) + " (a pair table is [pairs.A.B], A and B materials, " +
                   "or B = walls or a wall's name)");
      // [pairs.A.walls] first: a single wall's table defaults to it.
      const toml::table& at = *anode.as_table();
      const ContactParams* all_walls = nullptr;
      if (const toml::node* wn = at.get("walls"); wn && wn->is_table()) {
        mc.wall_pairs.push_back(
            {{ia, -1}, read_law_as(law_info(mc.wall_law(-1)), ("pairs." + a + ".walls").c_str(), mc.wall)});
        all_walls = &mc.wall_pairs.back().second;
      }
      const ContactParams all_copy = all_walls ? *all_walls : ContactParams{};
      for (const auto& [bkey, bnode] : at) {
        const std::string b(bkey.str()), sec = "pairs." + a + "." + b;
        if (!bnode.is_table() || b == "walls") continue;  // plain keys: reported as unknown
        if (const int w = wall_index(b); w >= 0) {
          if (w >= 4 && !three_d)
            r.fail(sec, "[" + sec + "]", "the back and front walls exist in 3D only (simulation.dimension = 3)");
          const bool own_law = mc.wall_law(w) != mc.wall_law(-1);  // [pairs.A.walls] has the other law's keys
          const ContactParams def = all_walls && !own_law ? all_copy : mc.wall_params(static_cast<std::size_t>(w));
          mc.wall_pairs.push_back({{ia, w}, read_law_as(law_info(mc.wall_law(w)), sec.c_str(), def)});
          continue;
        }
        const int ib = mc.find(b);
        if (ib < 0)
          r.fail(sec, "[" + sec + "]",
                 "no such material or wall" + did_you_mean(b, known()) + " (materials: " + mc.names() + ")");
        if (ia == ib)
          r.fail(sec, "[" + sec + "]",
                 "a material with itself: its parameters are [materials." + a + "] (or [material])");
        if (mc.pair_table(ia, ib))
          r.fail(sec, "[" + sec + "]", "given twice ([pairs." + a + "." + b + "] and [pairs." + b + "." + a + "])");
        mc.pairs.push_back(
            {{std::min(ia, ib), std::max(ia, ib)}, read_law(sec.c_str(), mix_params(mc.law, mc.of(ia), mc.of(ib)))});
      }
    }
  }
  if (mc.mixing == MixingRule::none)
    for (int a = 0; a < mc.count(); ++a)
      for (int b = a + 1; b < mc.count(); ++b)
        if (!mc.pair_table(a, b))
          r.fail("material.mixing", "\"none\"",
                 "materials '" + mc.name_of(a) + "' and '" + mc.name_of(b) + "' have no pair law: add [pairs." +
                     mc.name_of(a) + "." + mc.name_of(b) + "] (or material.mixing = \"harmonic\")");
  c.particles.material = r.string("particles", "material", c.particles.material);
  c.particles.intruder_material = r.string("particles", "intruder_material", c.particles.intruder_material);
  for (const auto& [key, value] : {std::pair<const char*, const std::string*>{"material", &c.particles.material},
                                   {"intruder_material", &c.particles.intruder_material}})
    if (!value->empty() && mc.find(*value) < 0)
      r.fail(std::string("particles.") + key, "\"" + *value + "\"", "no such material" + did_you_mean(*value, known()));
}

Config parse_config(const std::string& text, const std::string& source, const std::vector<std::string>& overrides,
                    const std::vector<std::string>& origins) {
  toml::table root;
  reject_unsafe_non_ascii(text, source);
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw InputError(source + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) +
                     ": malformed TOML: " + std::string(e.description()));
  }
  std::map<std::string, std::string> origin_of;
  for (std::size_t k = 0; k < overrides.size(); ++k) {
    const std::string origin = k < origins.size() && !origins[k].empty() ? origins[k] : "--set " + overrides[k];
    origin_of[apply_override(root, overrides[k], source, origin)] = origin;
  }

  for (auto& [sec, node] : root) {
    static const std::set<std::string> sections = {"simulation", "particles", "material", "materials", "pairs",
                                                   "walls",      "box",       "shaking",  "gravity",   "neighbours",
                                                   "parallel",   "output",    "observe"};
    if (!sections.count(std::string(sec.str()))) {
      std::string origin = source;
      for (auto& [key, o] : origin_of)
        if (key.rfind(std::string(sec.str()) + ".", 0) == 0) origin = o;
      throw InputError(
          origin + ": unknown section [" + std::string(sec.str()) + "]" +
          did_you_mean(std::string(sec.str()), std::vector<std::string>(sections.begin(), sections.end())));
    }
  }
  Config c;
  c.source = source;
  Reader r(root, source, origin_of);
  Check ck{r};

  auto& sim = c.simulation;
  sim.dimension = static_cast<int>(r.integer_in("simulation", "dimension", sim.dimension, 2, 3));
  const bool three_d = sim.dimension == 3;
  sim.steps = r.integer("simulation", "steps", sim.steps);
  if (sim.steps < 0) r.fail("simulation.steps", std::to_string(sim.steps), "must be >= 0");
  sim.dt = r.number("simulation", "dt", sim.dt);
  if (r.find("simulation", "dt") && !(sim.dt > 0)) ck.positive("simulation.dt", sim.dt);
  sim.dt_fraction = r.number("simulation", "dt_fraction", sim.dt_fraction);
  if (r.find("simulation", "dt_fraction")) ck.positive("simulation.dt_fraction", sim.dt_fraction);
  sim.allow_large_dt = r.boolean("simulation", "allow_large_dt", sim.allow_large_dt);
  sim.integrator = r.choice("simulation", "integrator", sim.integrator, integrator_choices());
  sim.detector = r.choice("simulation", "detector", sim.detector, detector_names);
  if (sim.dt_fraction < 0) sim.dt_fraction = integrator_info(sim.integrator).default_dt_fraction;
  sim.trace_every = r.integer("simulation", "trace_every", sim.trace_every);
  if (sim.trace_every < 1) r.fail("simulation.trace_every", std::to_string(sim.trace_every), "must be >= 1");
  sim.energy_budget = r.boolean("simulation", "energy_budget", sim.energy_budget);
  sim.max_overlap = r.number("simulation", "max_overlap", sim.max_overlap);
  ck.positive("simulation.max_overlap", sim.max_overlap);
  sim.quiet = r.boolean("simulation", "quiet", sim.quiet);

  auto& p = c.particles;
  p.file = r.string("particles", "file", p.file);
  p.count = r.integer("particles", "count", p.count);
  p.radius = r.number("particles", "radius", p.radius);
  ck.positive("particles.radius", p.radius);
  p.polydispersity = r.number("particles", "polydispersity", p.polydispersity);
  ck.non_negative("particles.polydispersity", p.polydispersity);
  ck.below("particles.polydispersity", p.polydispersity, 1.0);
  p.density = r.number("particles", "density", p.density);
  ck.positive("particles.density", p.density);
  p.layout = r.choice("particles", "layout", p.layout, string_choices(layout_names));
  p.gap = r.number("particles", "gap", p.gap);
  ck.non_negative("particles.gap", p.gap);
  const long seed = r.integer("particles", "seed", static_cast<long>(p.seed));
  if (seed < 0) r.fail("particles.seed", std::to_string(seed), "must be >= 0");
  p.seed = static_cast<std::uint64_t>(seed);
  p.velocity_spread = r.number("particles", "velocity_spread", p.velocity_spread);
  ck.non_negative("particles.velocity_spread", p.velocity_spread);
  p.intruder_factor = r.number("particles", "intruder_factor", p.intruder_factor);
  ck.non_negative("particles.intruder_factor", p.intruder_factor);
  p.max_start_overlap = r.number("particles", "max_start_overlap", p.max_start_overlap);
  ck.non_negative("particles.max_start_overlap", p.max_start_overlap);
  if (p.file.empty() && p.count < 1)
    r.fail("particles.count", std::to_string(p.count), "must be >= 1 (or give particles.file)");

  c.material.law = r.choice("material", "law", c.material.law, law_choices());
  // The law's parameters from its registry row; [walls] defaults to the grain law.
  const LawInfo& law = law_info(c.material.law);
  auto read_law_as = [&](const LawInfo& law, const char* sec, ContactParams def) {
    const std::string s(sec);
    ContactParams params = def;
    for (std::size_t k = 0; k < law.param_count; ++k) {
      const LawParam& lp = law.params[k];
      double& v = params.*(lp.field);
      v = r.number(s, lp.key, v);
      const std::string key = s + "." + lp.key;
      // A section's own damping wins over the damping_per_mass it inherits; both > 0 in one
      // section is ambiguous (damping = 0 beside damping_per_mass is not: --set can add one).
      if (lp.field == &ContactParams::zeta && r.find(s, "damping") && !r.find(s, "damping_per_mass"))
        params.damping_per_mass = 0.0;
      if (lp.field == &ContactParams::damping_per_mass && v > 0.0 && params.zeta > 0.0 && r.find(s, "damping") &&
          r.find(s, "damping_per_mass"))
        r.fail(key, Check::fmt(v), "give either " + s + ".damping or " + key + " (or set " + s + ".damping = 0)");
      switch (lp.check) {
        case LawParam::Check::positive:
          ck.positive(key.c_str(), v);
          break;
        case LawParam::Check::non_negative:
          ck.non_negative(key.c_str(), v);
          break;
        case LawParam::Check::unit_interval:
          if (!(v > 0 && v <= 1)) r.fail(key, Check::fmt(v), "must be in (0, 1]");
          break;
        case LawParam::Check::below_half:
          if (!(v >= 0 && v < 0.5)) r.fail(key, Check::fmt(v), "must be in [0, 0.5)");
          break;
      }
    }
    return params;
  };
  auto read_law = [&](const char* sec, ContactParams def) { return read_law_as(law, sec, def); };
  c.material.grain = read_law("material", ContactParams{});
  // The walls' law: [walls] law (every wall's, default material.law), [walls.bottom] law ...
  if (r.find("walls", "law")) c.material.walls_law = r.choice("walls", "law", c.material.law, law_choices());
  c.material.wall = read_law_as(law_info(c.material.wall_law(-1)), "walls", c.material.grain);
  // Each wall may have its own parameters ([walls.bottom] ...), defaulting to [walls].
  for (std::size_t w = 0; w < wall_section_names.size(); ++w) {
    const toml::node* walls = root.get("walls");
    if (walls && walls->is_table() && walls->as_table()->get(wall_section_names[w])) {
      const std::string sec = std::string("walls.") + wall_section_names[w];
      if (r.find(sec, "law")) c.material.wall_law_own[w] = r.choice(sec, "law", c.material.law, law_choices());
      c.material.walls[w] =
          read_law_as(law_info(c.material.wall_law(static_cast<int>(w))), sec.c_str(), c.material.wall);
    }
  }
  for (std::size_t w = 4; w < 6; ++w)  // back, front
    if (c.material.walls[w] && !three_d)
      r.fail(std::string("walls.") + wall_section_names[w], "[walls." + std::string(wall_section_names[w]) + "]",
             "the back and front walls exist in 3D only (simulation.dimension = 3)");
  read_materials(root, r, c, read_law, read_law_as);

  auto& b = c.box;
  b.width = r.number("box", "width", b.width);
  ck.positive("box.width", b.width);
  b.height = r.number("box", "height", b.height);
  ck.positive("box.height", b.height);
  b.walls[0] = r.boolean("box", "bottom", b.walls[0]);
  b.walls[1] = r.boolean("box", "top", b.walls[1]);
  b.walls[2] = r.boolean("box", "left", b.walls[2]);
  b.walls[3] = r.boolean("box", "right", b.walls[3]);
  if (three_d) {
    if (!r.find("box", "depth"))
      r.fail("box.depth", "(missing)", "a 3D box (simulation.dimension = 3) needs its depth along z");
    b.depth = r.number("box", "depth", b.depth);
    ck.positive("box.depth", b.depth);
    b.walls[4] = r.boolean("box", "back", b.walls[4]);
    b.walls[5] = r.boolean("box", "front", b.walls[5]);
  } else {
    for (const char* k : {"depth", "back", "front"})
      if (const auto* n = r.find("box", k))
        r.fail(std::string("box.") + k, show(*n), "a key of 3D boxes only (set simulation.dimension = 3)");
  }

  auto& sh = c.shaking;
  sh.gamma = r.number("shaking", "gamma", sh.gamma);
  ck.non_negative("shaking.gamma", sh.gamma);
  const bool has_amp = r.find("shaking", "amplitude") != nullptr;
  sh.amplitude = r.number("shaking", "amplitude", sh.amplitude);
  if (has_amp) ck.non_negative("shaking.amplitude", sh.amplitude);
  if (has_amp && r.find("shaking", "gamma"))
    r.fail("shaking.amplitude", Check::fmt(sh.amplitude), "give either shaking.gamma or shaking.amplitude, not both");
  sh.period = r.number("shaking", "period", sh.period);
  ck.non_negative("shaking.period", sh.period);
  sh.period_steps = r.integer("shaking", "period_steps", sh.period_steps);
  if (sh.period_steps < 0) r.fail("shaking.period_steps", std::to_string(sh.period_steps), "must be >= 0");
  if (sh.period > 0 && sh.period_steps > 0)
    r.fail("shaking.period", Check::fmt(sh.period), "give either shaking.period or shaking.period_steps, not both");
  if ((sh.gamma > 0 || sh.amplitude > 0) && sh.period == 0 && sh.period_steps == 0)
    r.fail("shaking.period", "0", "shaking needs shaking.period or shaking.period_steps");
  sh.start_time = r.number("shaking", "start_time", sh.start_time);
  ck.non_negative("shaking.start_time", sh.start_time);
  sh.start_steps = r.integer("shaking", "start_steps", sh.start_steps);
  if (sh.start_steps < 0) r.fail("shaking.start_steps", std::to_string(sh.start_steps), "must be >= 0");

  sh.start_phase = r.number("shaking", "start_phase", sh.start_phase);
  if (!(sh.start_phase >= 0 && sh.start_phase < 1))
    r.fail("shaking.start_phase", Check::fmt(sh.start_phase), "must be in [0, 1)");
  sh.wall_velocity =
      r.choice("shaking", "wall_velocity", sh.wall_velocity, enum_choices<WallVelocityTime>(wall_velocity_names));

  c.gravity = r.vecn("gravity", "vector", c.gravity, three_d ? 3 : 2,
                     three_d ? " in 3D (simulation.dimension = 3)" : " in 2D (simulation.dimension = 2)");

  auto& nb = c.neighbours;
  nb.skin = r.number("neighbours", "skin", nb.skin);
  if (r.find("neighbours", "skin")) ck.non_negative("neighbours.skin", nb.skin);
  nb.skin_fraction = r.number("neighbours", "skin_fraction", nb.skin_fraction);
  ck.non_negative("neighbours.skin_fraction", nb.skin_fraction);
  nb.rebuild_every = r.integer("neighbours", "rebuild_every", nb.rebuild_every);
  if (nb.rebuild_every < 0) r.fail("neighbours.rebuild_every", std::to_string(nb.rebuild_every), "must be >= 0");
  nb.wall_list = r.boolean("neighbours", "wall_list", nb.wall_list);
  nb.drift = r.boolean("neighbours", "drift", nb.drift);
  nb.insertion = r.choice("neighbours", "cell_insertion", nb.insertion, cell_insertion_names);

  auto& par = c.parallel;
  par.backend = r.choice("parallel", "backend", par.backend, backend_names);
  par.threads = static_cast<int>(r.integer_in("parallel", "threads", par.threads, 1, max_threads));
  par.schedule = r.choice("parallel", "schedule", par.schedule, string_choices(schedule_names));
  par.chunk = static_cast<int>(r.integer_in("parallel", "chunk", par.chunk, 0, std::numeric_limits<int>::max()));
  par.partitioner = r.choice("parallel", "partitioner", par.partitioner, string_choices(partitioner_names));
  par.grain = r.integer_in("parallel", "grain", par.grain, 1, std::numeric_limits<std::uint32_t>::max());
  par.force_mode = r.choice("parallel", "force_mode", par.force_mode, force_mode_names);
  par.simd = r.choice("parallel", "simd", par.simd, string_choices(simd_names));
  par.fuse = r.boolean("parallel", "fuse", par.fuse);
  par.rebalance = r.number("parallel", "rebalance", par.rebalance);
  ck.positive("parallel.rebalance", par.rebalance);

  auto& o = c.output;
  o.vtk = r.boolean("output", "vtk", o.vtk);
  o.every = r.integer("output", "every", o.every);
  if (o.every < 0) r.fail("output.every", std::to_string(o.every), "must be >= 0");
  o.interval = r.number("output", "interval", o.interval);
  ck.non_negative("output.interval", o.interval);
  o.strobe_phase = r.number("output", "strobe_phase", o.strobe_phase);
  if (r.find("output", "strobe_phase") && !(o.strobe_phase >= 0 && o.strobe_phase < 1))
    r.fail("output.strobe_phase", Check::fmt(o.strobe_phase), "must be in [0, 1)");
  o.contacts = r.boolean("output", "contacts", o.contacts);
  o.checkpoint_every = r.integer("output", "checkpoint_every", o.checkpoint_every);
  if (o.checkpoint_every < 0) r.fail("output.checkpoint_every", std::to_string(o.checkpoint_every), "must be >= 0");
  o.checkpoint_interval = r.number("output", "checkpoint_interval", o.checkpoint_interval);
  ck.non_negative("output.checkpoint_interval", o.checkpoint_interval);
  o.final_state = r.boolean("output", "final_state", o.final_state);

  auto& ob = c.observe;
  ob.convection_nx =
      static_cast<int>(r.integer_in("observe", "convection_nx", ob.convection_nx, 0, max_convection_bins));
  ob.convection_ny =
      static_cast<int>(r.integer_in("observe", "convection_ny", ob.convection_ny, 0, max_convection_bins));
  // Half a grid is an error; a 0 given on purpose turns the grid off (convection_nx = 0).
  const bool nx_zero_given = ob.convection_nx == 0 && r.find("observe", "convection_nx");
  const bool ny_zero_given = ob.convection_ny == 0 && r.find("observe", "convection_ny");
  if ((ob.convection_nx > 0) != (ob.convection_ny > 0) && !nx_zero_given && !ny_zero_given) {
    const bool nx_set = ob.convection_nx > 0;
    r.fail(nx_set ? "observe.convection_ny" : "observe.convection_nx", "0",
           std::string("the convection grid needs both observe.convection_nx and observe.convection_ny (") +
               (nx_set ? "observe.convection_nx" : "observe.convection_ny") + " = " +
               std::to_string(nx_set ? ob.convection_nx : ob.convection_ny) + ")");
  }
  ob.convection_every = r.integer("observe", "convection_every", ob.convection_every);
  if (ob.convection_every < 1) r.fail("observe.convection_every", std::to_string(ob.convection_every), "must be >= 1");
  ob.convection_phase = r.number("observe", "convection_phase", ob.convection_phase);
  if (r.find("observe", "convection_phase") && !(ob.convection_phase >= 0 && ob.convection_phase < 1))
    r.fail("observe.convection_phase", Check::fmt(ob.convection_phase), "must be in [0, 1)");
  ob.strobe_phase = r.number("observe", "strobe_phase", ob.strobe_phase);
  if (r.find("observe", "strobe_phase") && !(ob.strobe_phase >= 0 && ob.strobe_phase < 1))
    r.fail("observe.strobe_phase", Check::fmt(ob.strobe_phase), "must be in [0, 1)");

  r.reject_unknown();
  std::ostringstream os;
  os << root;
  c.toml_text = os.str();
  return c;
}

Config load_config(const std::string& path, const std::vector<std::string>& overrides,
                   const std::vector<std::string>& origins) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(path + ": cannot open config file");
  if (S_ISDIR(st.st_mode)) throw InputError(path + ": is a directory, not a config file");
  if (!S_ISREG(st.st_mode)) throw InputError(path + ": not a regular file (a config file is a TOML text file)");
  if (static_cast<std::uintmax_t>(st.st_size) > max_config_bytes)
    throw InputError(path + ": " + std::to_string(st.st_size) + " bytes, more than a config file may have (" +
                     std::to_string(max_config_bytes >> 20) + " MiB)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open config file");
  std::string text(static_cast<std::size_t>(st.st_size), '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    throw InputError(path + ": the config file is empty (it needs at least [particles] count or file)");
  Config c = parse_config(text, path, overrides, origins);
  // A relative particle file is found next to the configuration, not in the working directory.
  namespace fs = std::filesystem;
  if (!c.particles.file.empty() && fs::path(c.particles.file).is_relative())
    c.particles.file = (fs::path(path).parent_path() / c.particles.file).lexically_normal().string();
  return c;
}

namespace {

std::string toml_string(const std::string& v) {
  std::string out = "\"";
  for (const char ch : v) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (u < 0x20 || u == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", u);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

std::string toml_number(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, r.ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // a TOML float, not an integer
  return s;
}

class TomlOut {
 public:
  void section(const char* name) { os_ << (os_.tellp() > 0 ? "\n[" : "[") << name << "]\n"; }
  void num(const char* k, double v) { os_ << k << " = " << toml_number(v) << "\n"; }
  void integer(const char* k, long v) { os_ << k << " = " << v << "\n"; }
  void boolean(const char* k, bool v) { os_ << k << " = " << (v ? "true" : "false") << "\n"; }
  void str(const char* k, const std::string& v) { os_ << k << " = " << toml_string(v) << "\n"; }
  void comment(const std::string& text) { os_ << "# " << text << "\n"; }
  void raw(const std::string& line) { os_ << line << "\n"; }
  std::string text() const { return os_.str(); }

 private:
  std::ostringstream os_;
};

}  // namespace

Config default_config() {
  Config c;
  c.simulation.dt_fraction = integrator_info(c.simulation.integrator).default_dt_fraction;
  return c;
}

std::string config_to_toml(const Config& c) {
  TomlOut t;
  const auto& sim = c.simulation;
  t.section("simulation");
  t.integer("dimension", sim.dimension);
  t.integer("steps", sim.steps);
  if (sim.dt > 0)
    t.num("dt", sim.dt);
  else
    t.comment("dt unset: dt = dt_fraction * t_c");
  t.num("dt_fraction", sim.dt_fraction);
  t.boolean("allow_large_dt", sim.allow_large_dt);
  t.str("integrator", to_string(sim.integrator));
  t.str("detector", to_string(sim.detector));
  t.integer("trace_every", sim.trace_every);
  t.boolean("energy_budget", sim.energy_budget);
  t.num("max_overlap", sim.max_overlap);
  t.boolean("quiet", sim.quiet);

  const auto& p = c.particles;
  t.section("particles");
  if (!p.file.empty()) t.str("file", p.file);
  t.integer("count", p.count);
  t.num("radius", p.radius);
  t.num("polydispersity", p.polydispersity);
  t.num("density", p.density);
  t.str("layout", p.layout);
  t.num("gap", p.gap);
  t.integer("seed", static_cast<long>(p.seed));
  t.num("velocity_spread", p.velocity_spread);
  t.num("intruder_factor", p.intruder_factor);
  if (!p.material.empty()) t.str("material", p.material);
  if (!p.intruder_material.empty()) t.str("intruder_material", p.intruder_material);
  t.num("max_start_overlap", p.max_start_overlap);

  auto write_law_as = [&](LawKind kind, const char* sec, const ContactParams& params, bool with_name) {
    const LawInfo& law = law_info(kind);
    t.section(sec);
    if (with_name) t.str("law", law.name);
    for (std::size_t k = 0; k < law.param_count; ++k) {
      if (law.params[k].field == &ContactParams::damping_per_mass && params.damping_per_mass == 0.0) continue;
      t.num(law.params[k].key, params.*(law.params[k].field));
    }
  };
  auto write_law = [&](const char* sec, const ContactParams& params, bool with_name) {
    write_law_as(c.material.law, sec, params, with_name);
  };
  const MaterialConfig& mc = c.material;
  const bool several = mc.count() > 1 || !mc.wall_pairs.empty();
  write_law("material", mc.grain, true);
  if (several || mc.name != MaterialConfig{}.name) t.str("name", mc.name);
  if (several || mc.mixing != MixingRule::harmonic) t.str("mixing", mixing_names[static_cast<std::size_t>(mc.mixing)]);
  if (mc.lever_arm != LeverArm::contact_point)
    t.str("lever_arm", lever_arm_names[static_cast<std::size_t>(mc.lever_arm)]);
  write_law_as(mc.wall_law(-1), "walls", mc.wall, mc.walls_law.has_value());
  for (std::size_t w = 0; w < wall_section_names.size(); ++w)
    if (mc.walls[w])
      write_law_as(mc.wall_law(static_cast<int>(w)), (std::string("walls.") + wall_section_names[w]).c_str(),
                   *mc.walls[w], mc.wall_law_own[w].has_value());
  for (const Material& m : mc.extra) {
    write_law(("materials." + m.name).c_str(), m.params, false);
    if (m.density > 0) t.num("density", m.density);
  }
  for (const auto& [ab, params] : mc.pairs)
    write_law(("pairs." + mc.name_of(ab.first) + "." + mc.name_of(ab.second)).c_str(), params, false);
  for (const auto& [aw, params] : mc.wall_pairs)
    write_law_as(mc.wall_law(aw.second),
                 ("pairs." + mc.name_of(aw.first) + "." +
                  (aw.second < 0 ? std::string("walls") : wall_section_names[static_cast<std::size_t>(aw.second)]))
                     .c_str(),
                 params, false);

  t.section("box");
  t.num("width", c.box.width);
  t.num("height", c.box.height);
  t.boolean("bottom", c.box.walls[0]);
  t.boolean("top", c.box.walls[1]);
  t.boolean("left", c.box.walls[2]);
  t.boolean("right", c.box.walls[3]);
  if (sim.dimension == 3) {
    t.num("depth", c.box.depth);
    t.boolean("back", c.box.walls[4]);
    t.boolean("front", c.box.walls[5]);
  }

  const auto& sh = c.shaking;
  t.section("shaking");
  if (sh.amplitude >= 0)
    t.num("amplitude", sh.amplitude);
  else
    t.num("gamma", sh.gamma);
  if (sh.period_steps > 0)
    t.integer("period_steps", sh.period_steps);
  else
    t.num("period", sh.period);
  t.num("start_time", sh.start_time);
  t.integer("start_steps", sh.start_steps);
  t.num("start_phase", sh.start_phase);
  if (sh.wall_velocity != WallVelocityTime::grains)
    t.str("wall_velocity", wall_velocity_names[static_cast<std::size_t>(sh.wall_velocity)]);

  t.section("gravity");
  t.raw("vector = [" + toml_number(c.gravity[0]) + ", " + toml_number(c.gravity[1]) +
        (sim.dimension == 3 ? ", " + toml_number(c.gravity[2]) : std::string()) + "]");

  const auto& nb = c.neighbours;
  t.section("neighbours");
  if (nb.skin >= 0)
    t.num("skin", nb.skin);
  else
    t.comment("skin unset: skin = skin_fraction * mean radius");
  t.num("skin_fraction", nb.skin_fraction);
  t.integer("rebuild_every", nb.rebuild_every);
  t.str("cell_insertion", to_string(nb.insertion));
  t.boolean("wall_list", nb.wall_list);
  t.boolean("drift", nb.drift);

  const auto& par = c.parallel;
  t.section("parallel");
  t.str("backend", to_string(par.backend));
  t.integer("threads", par.threads);
  t.str("schedule", par.schedule);
  t.integer("chunk", par.chunk);
  t.str("partitioner", par.partitioner);
  t.integer("grain", par.grain);
  t.str("force_mode", to_string(par.force_mode));
  t.str("simd", par.simd);
  t.boolean("fuse", par.fuse);
  t.num("rebalance", par.rebalance);

  const auto& o = c.output;
  t.section("output");
  t.boolean("vtk", o.vtk);
  t.integer("every", o.every);
  t.num("interval", o.interval);
  if (o.strobe_phase >= 0)
    t.num("strobe_phase", o.strobe_phase);
  else
    t.comment("strobe_phase unset: no stroboscopic frames");
  t.boolean("contacts", o.contacts);
  t.integer("checkpoint_every", o.checkpoint_every);
  t.num("checkpoint_interval", o.checkpoint_interval);
  t.boolean("final_state", o.final_state);

  const auto& ob = c.observe;
  t.section("observe");
  t.integer("convection_nx", ob.convection_nx);
  t.integer("convection_ny", ob.convection_ny);
  t.integer("convection_every", ob.convection_every);
  if (ob.convection_phase >= 0)
    t.num("convection_phase", ob.convection_phase);
  else
    t.comment("convection_phase unset: every convection_every steps");
  if (ob.strobe_phase >= 0)
    t.num("strobe_phase", ob.strobe_phase);
  else
    t.comment("strobe_phase unset: no strobe.csv");
  return t.text();
}

}  // namespace grainflow
