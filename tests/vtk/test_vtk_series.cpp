// Tests of grainflow_vtk: .vtp/.vti round trips through the VTK readers, .pvd collections,
// the async writer and its error reporting.
#include <unistd.h>
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <vtkAOSDataArrayTemplate.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkIdList.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkXMLDataElement.h>
#include <vtkXMLDataParser.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLPolyDataReader.h>

#include "engine/io/vtk/vtk_series.hpp"

namespace fs = std::filesystem;
using namespace grainflow::io;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("grainflow_vtk_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Frame random_frame(std::size_t n, std::size_t contacts, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto v3 = [&] { return std::array<double, 3>{u(rng), u(rng), u(rng)}; };
  Frame f;
  f.step = seed;
  f.time = 0.1 * seed + 1e-13;
  for (std::size_t k = 0; k < n; ++k) {
    f.grains.id.push_back(static_cast<std::int64_t>(k) * 1000003 + (std::int64_t{1} << 40));
    f.grains.position.push_back(v3());
    f.grains.radius.push_back(0.5 + 0.25 * u(rng));
    f.grains.velocity.push_back(v3());
    f.grains.angular_velocity.push_back({0.0, 0.0, u(rng)});
    f.grains.force.push_back(v3());
    f.grains.coordination.push_back(static_cast<std::int32_t>(k % 7));
    f.grains.type.push_back(static_cast<std::uint8_t>(k % 2));
  }
  for (std::size_t k = 0; k < contacts; ++k) {
    f.contacts.i.push_back(static_cast<std::int32_t>(k % n));
    f.contacts.j.push_back(static_cast<std::int32_t>((k * 7 + 1) % n));
    f.contacts.normal_force.push_back(u(rng));
    f.contacts.tangential_force.push_back(u(rng));
    f.contacts.overlap.push_back(1e-3 * u(rng));
    f.contacts.sliding.push_back(static_cast<std::uint8_t>(k % 3 == 0));
  }
  const double w = 10.0, h = 8.0;
  f.box.a = {{0, 0, 0}, {0, h, 0}, {0, 0, 0}, {w, 0, 0}};
  f.box.b = {{w, 0, 0}, {w, h, 0}, {0, h, 0}, {w, h, 0}};
  f.box.wall = {0, 1, 2, 3};
  return f;
}

vtkSmartPointer<vtkPolyData> read_vtp(const fs::path& p) {
  auto r = vtkSmartPointer<vtkXMLPolyDataReader>::New();
  r->SetFileName(p.c_str());
  r->Update();
  REQUIRE(r->GetErrorCode() == 0);
  return r->GetOutput();
}

// Compares every tuple of a read-back array with the source values, exactly.
template <class T>
void check_array(vtkDataArray* a, const std::vector<T>& want) {
  REQUIRE(a != nullptr);
  REQUIRE(a->GetNumberOfComponents() == 1);
  REQUIRE(a->GetNumberOfTuples() == static_cast<vtkIdType>(want.size()));
  for (std::size_t k = 0; k < want.size(); ++k) REQUIRE(a->GetComponent(k, 0) == double(want[k]));
}

void check_vec3(vtkDataArray* a, const std::vector<std::array<double, 3>>& want) {
  REQUIRE(a != nullptr);
  REQUIRE(a->GetDataType() == VTK_DOUBLE);
  REQUIRE(a->GetNumberOfComponents() == 3);
  REQUIRE(a->GetNumberOfTuples() == static_cast<vtkIdType>(want.size()));
  for (std::size_t k = 0; k < want.size(); ++k)
    for (int c = 0; c < 3; ++c) REQUIRE(a->GetComponent(k, c) == want[k][c]);
}

// Times of the DataSet entries of a .pvd, parsed as XML by VTK's own parser.
std::vector<double> pvd_times(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  REQUIRE(text.size() > 11);
  REQUIRE(text.substr(text.find_last_not_of("\n") - 9, 10) == "</VTKFile>");
  auto parser = vtkSmartPointer<vtkXMLDataParser>::New();
  parser->SetFileName(p.c_str());
  REQUIRE(parser->Parse() == 1);
  vtkXMLDataElement* root = parser->GetRootElement();
  REQUIRE(std::string(root->GetName()) == "VTKFile");
  REQUIRE(std::string(root->GetAttribute("type")) == "Collection");
  vtkXMLDataElement* coll = root->GetNestedElement(0);
  std::vector<double> times;
  for (int k = 0; k < coll->GetNumberOfNestedElements(); ++k) {
    vtkXMLDataElement* ds = coll->GetNestedElement(k);
    REQUIRE(std::string(ds->GetName()) == "DataSet");
    REQUIRE(fs::exists(p.parent_path() / ds->GetAttribute("file")));
    times.push_back(std::strtod(ds->GetAttribute("timestep"), nullptr));
  }
  return times;
}

}  // namespace

TEST_CASE("grains, contacts and box .vtp files round-trip exactly", "[vtk]") {
  const fs::path dir = fresh_dir("roundtrip");
  const Frame f = random_frame(50, 80, 42);

  write_grains_vtp((dir / "g.vtp").string(), f);
  REQUIRE(fs::exists(dir / "g.vtp"));
  REQUIRE_FALSE(fs::exists(dir / "g.vtp.tmp"));
  auto g = read_vtp(dir / "g.vtp");
  REQUIRE(g->GetNumberOfPoints() == 50);
  REQUIRE(g->GetNumberOfVerts() == 50);
  REQUIRE(g->GetPoints()->GetDataType() == VTK_DOUBLE);
  for (vtkIdType k = 0; k < 50; ++k) {
    double p[3];
    g->GetPoint(k, p);
    for (int c = 0; c < 3; ++c) REQUIRE(p[c] == f.grains.position[k][c]);
  }
  vtkPointData* pd = g->GetPointData();
  auto* id = vtkAOSDataArrayTemplate<vtkTypeInt64>::FastDownCast(pd->GetArray("id"));
  REQUIRE(id != nullptr);
  for (vtkIdType k = 0; k < 50; ++k) REQUIRE(id->GetValue(k) == f.grains.id[k]);
  check_array(pd->GetArray("radius"), f.grains.radius);
  check_vec3(pd->GetArray("velocity"), f.grains.velocity);
  check_vec3(pd->GetArray("angular_velocity"), f.grains.angular_velocity);
  check_vec3(pd->GetArray("force"), f.grains.force);
  check_array(pd->GetArray("coordination"), f.grains.coordination);
  REQUIRE(pd->GetArray("coordination")->GetDataType() == VTK_INT);
  check_array(pd->GetArray("type"), f.grains.type);
  REQUIRE(pd->GetArray("type")->GetDataType() == VTK_UNSIGNED_CHAR);
  REQUIRE(pd->GetVectors() != nullptr);
  REQUIRE(std::string(pd->GetVectors()->GetName()) == "velocity");
  REQUIRE(pd->GetScalars() == nullptr);

  write_contacts_vtp((dir / "c.vtp").string(), f);
  auto c = read_vtp(dir / "c.vtp");
  REQUIRE(c->GetNumberOfPoints() == 50);
  REQUIRE(c->GetNumberOfLines() == 80);
  auto ids = vtkSmartPointer<vtkIdList>::New();
  c->GetLines()->InitTraversal();
  for (std::size_t k = 0; k < 80; ++k) {
    REQUIRE(c->GetLines()->GetNextCell(ids) == 1);
    REQUIRE(ids->GetNumberOfIds() == 2);
    REQUIRE(ids->GetId(0) == f.contacts.i[k]);
    REQUIRE(ids->GetId(1) == f.contacts.j[k]);
  }
  check_array(c->GetCellData()->GetArray("normal_force"), f.contacts.normal_force);
  check_array(c->GetCellData()->GetArray("tangential_force"), f.contacts.tangential_force);
  check_array(c->GetCellData()->GetArray("overlap"), f.contacts.overlap);
  check_array(c->GetCellData()->GetArray("sliding"), f.contacts.sliding);

  write_box_vtp((dir / "b.vtp").string(), f);
  auto b = read_vtp(dir / "b.vtp");
  REQUIRE(b->GetNumberOfLines() == 4);
  REQUIRE(b->GetNumberOfPoints() == 8);
  check_array(b->GetCellData()->GetArray("wall"), f.box.wall);
  double p[3];
  b->GetPoint(3, p);  // end of segment 1 (top wall)
  REQUIRE((p[0] == f.box.b[1][0] && p[1] == f.box.b[1][1]));

  Frame empty;
  write_contacts_vtp((dir / "empty.vtp").string(), empty);
  REQUIRE(read_vtp(dir / "empty.vtp")->GetNumberOfLines() == 0);
  fs::remove_all(dir);
}

TEST_CASE("writers reject bad frames and report write failures", "[vtk]") {
  const fs::path dir = fresh_dir("errors");
  Frame f = random_frame(10, 5, 1);
  f.grains.radius.pop_back();
  REQUIRE_THROWS_AS(write_grains_vtp((dir / "g.vtp").string(), f), std::invalid_argument);
  f = random_frame(10, 5, 1);
  f.contacts.j[2] = 10;
  REQUIRE_THROWS_AS(write_contacts_vtp((dir / "c.vtp").string(), f), std::invalid_argument);

  f = random_frame(10, 5, 1);
  const std::string missing = (dir / "no_such_dir" / "g.vtp").string();
  REQUIRE_THROWS_WITH(write_grains_vtp(missing, f), Catch::StartsWith("cannot write " + missing));

  // Disk full: the .tmp file is a symlink to /dev/full.
  if (fs::exists("/dev/full")) {
    const Frame big = random_frame(20000, 0, 2);
    const fs::path full = dir / "full.vtp";
    fs::create_symlink("/dev/full", full.string() + ".tmp");
    REQUIRE_THROWS_WITH(write_grains_vtp(full.string(), big), Catch::StartsWith("cannot write " + full.string()));
    REQUIRE_FALSE(fs::exists(full));
  }
  fs::remove_all(dir);
}

TEST_CASE("PvdCollection commits, resumes and truncates", "[vtk]") {
  const fs::path dir = fresh_dir("pvd");
  {
    PvdCollection pvd(dir.string(), "grains");
    for (int k = 0; k < 5; ++k) {
      Frame f = random_frame(5, 2, k);
      const std::string path = pvd.add(k, 0.25 * k);
      REQUIRE(path == (dir / "grains" / ("grains_00000" + std::to_string(k) + ".vtp")).string());
      write_grains_vtp(path, f);
      pvd.commit();
      const auto times = pvd_times(dir / "grains.pvd");
      REQUIRE(times.size() == static_cast<std::size_t>(k + 1));
      for (int t = 0; t <= k; ++t) REQUIRE(times[t] == 0.25 * t);
    }
    pvd.add(5, 1.25);  // added but never committed: not listed
  }
  REQUIRE(pvd_times(dir / "grains.pvd").size() == 5);

  PvdCollection resumed(dir.string(), "grains");
  resumed.load_existing();
  REQUIRE(resumed.size() == 5);
  resumed.truncate_after(0.5);
  REQUIRE(resumed.size() == 3);
  REQUIRE(pvd_times(dir / "grains.pvd") == std::vector<double>{0.0, 0.25, 0.5});
  write_grains_vtp(resumed.add(7, 0.1 + 0.6), random_frame(5, 2, 7));
  resumed.commit();
  REQUIRE(pvd_times(dir / "grains.pvd") == std::vector<double>{0.0, 0.25, 0.5, 0.1 + 0.6});
  fs::remove_all(dir);
}

TEST_CASE("SeriesWriter honours its options and resumes", "[vtk]") {
  const fs::path dir = fresh_dir("series");
  {
    SeriesWriter w(dir.string(), SeriesOptions{.write_box = true, .write_contacts = false});
    for (int k = 0; k < 3; ++k) w.write(random_frame(8, 4, k));
  }
  REQUIRE(pvd_times(dir / "grains.pvd").size() == 3);
  REQUIRE(pvd_times(dir / "box.pvd").size() == 3);
  REQUIRE_FALSE(fs::exists(dir / "contacts.pvd"));
  SeriesWriter w(dir.string());
  w.resume_after(0.15);  // frames at times ~0, 0.1, 0.2
  w.write(random_frame(8, 4, 5));
  REQUIRE(pvd_times(dir / "grains.pvd").size() == 3);
  REQUIRE(pvd_times(dir / "contacts.pvd").size() == 1);
  fs::remove_all(dir);
}

TEST_CASE("AsyncSeriesWriter writes every frame and reports failures", "[vtk]") {
  const fs::path dir = fresh_dir("async");
  {
    AsyncSeriesWriter w(SeriesWriter((dir / "run").string()), 2);
    for (int k = 0; k < 10; ++k) w.submit(random_frame(30, 20, k));
    w.finish();
    REQUIRE_FALSE(w.failed());
  }
  for (const char* s : {"grains", "box", "contacts"}) {
    REQUIRE(pvd_times(dir / "run" / (std::string(s) + ".pvd")).size() == 10);
    for (int k = 0; k < 10; ++k)
      REQUIRE(fs::exists(dir / "run" / s / (std::string(s) + "_00000" + std::to_string(k) + ".vtp")));
  }

  std::ofstream(dir / "a_file") << "x";  // a directory below a regular file cannot be made
  AsyncSeriesWriter bad(SeriesWriter((dir / "a_file" / "run").string()), 2);
  for (int k = 0; k < 10; ++k) bad.submit(random_frame(30, 20, k));  // must not block
  REQUIRE_THROWS_WITH(bad.finish(), Catch::StartsWith("cannot write"));
  REQUIRE(bad.failed());
  REQUIRE(bad.error().find("cannot write") == 0);
  fs::remove_all(dir);
}

TEST_CASE("velocity field .vti reads back with its dimensions and values", "[vtk]") {
  const fs::path dir = fresh_dir("vti");
  const int nx = 4, ny = 3;
  std::vector<double> vx, vy, n;
  for (int k = 0; k < nx * ny; ++k) {
    vx.push_back(0.1 * k + 1e-15);
    vy.push_back(-0.3 * k);
    n.push_back(k * k);
  }
  const fs::path p = dir / "field.vti";
  write_velocity_field_vti(p.string(), nx, ny, -1.0, 2.0, 0.5, 0.25, vx, vy, n);
  auto r = vtkSmartPointer<vtkXMLImageDataReader>::New();
  r->SetFileName(p.c_str());
  r->Update();
  vtkImageData* img = r->GetOutput();
  int dims[3];
  img->GetDimensions(dims);
  REQUIRE((dims[0] == nx + 1 && dims[1] == ny + 1 && dims[2] == 1));
  REQUIRE(img->GetNumberOfCells() == nx * ny);
  REQUIRE((img->GetOrigin()[0] == -1.0 && img->GetOrigin()[1] == 2.0));
  REQUIRE((img->GetSpacing()[0] == 0.5 && img->GetSpacing()[1] == 0.25));
  vtkDataArray* v = img->GetCellData()->GetArray("velocity");
  REQUIRE(v->GetNumberOfComponents() == 3);
  const int ix = 2, iy = 1, cell = ix + nx * iy;
  int ijk[3] = {ix, iy, 0};
  REQUIRE(img->ComputeCellId(ijk) == cell);
  for (int k = 0; k < nx * ny; ++k) {
    REQUIRE(v->GetComponent(k, 0) == vx[k]);
    REQUIRE(v->GetComponent(k, 1) == vy[k]);
    REQUIRE(v->GetComponent(k, 2) == 0.0);
  }
  check_array(img->GetCellData()->GetArray("samples"), n);
  REQUIRE_THROWS_AS(write_velocity_field_vti(p.string(), nx, ny, 0, 0, 1, 1, vx, vy, {}), std::invalid_argument);
  fs::remove_all(dir);
}
