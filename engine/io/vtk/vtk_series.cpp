// VTK XML writers (atomic tmp + rename), .pvd collections, and the background series writer.
#include "engine/io/vtk/vtk_series.hpp"

#include "engine/core/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <system_error>

#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkCommand.h>
#include <vtkDoubleArray.h>
#include <vtkErrorCode.h>
#include <vtkExecutive.h>
#include <vtkFieldData.h>
#include <vtkImageData.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkTypeInt32Array.h>
#include <vtkTypeInt64Array.h>
#include <vtkTypeUInt8Array.h>
#include <vtkXMLImageDataWriter.h>
#include <vtkXMLPolyDataWriter.h>

namespace grainflow::io {
namespace {
namespace fs = std::filesystem;
using Vec3s = std::vector<std::array<double, 3>>;

[[noreturn]] void fail(const std::string& path, const std::string& reason) {
  throw std::runtime_error("cannot write " + path + ": " + reason);
}

void check_size(std::size_t expected, std::size_t got, const char* what) {
  if (got != expected)
    throw std::invalid_argument(std::string("frame array '") + what + "' has " + std::to_string(got) +
                                " entries, expected " + std::to_string(expected));
}

// Receives the writer's ErrorEvents, so VTK does not print them and we can report them.
class ErrorCatcher : public vtkCommand {
 public:
  static ErrorCatcher* New() { return new ErrorCatcher; }
  void Execute(vtkObject*, unsigned long, void* data) override {
    if (data == nullptr || !message.empty()) return;
    message = static_cast<const char*>(data);
    if (auto p = message.find("): "); p != std::string::npos) message.erase(0, p + 3);
    while (!message.empty() && std::isspace(static_cast<unsigned char>(message.back()))) message.pop_back();
  }
  std::string message;
};

void write_xml(vtkXMLWriter* writer, vtkDataObject* data, const std::string& path) {
  const std::string tmp = path + ".tmp";
  auto catcher = vtkSmartPointer<ErrorCatcher>::New();
  writer->AddObserver(vtkCommand::ErrorEvent, catcher);
  auto silencer = vtkSmartPointer<ErrorCatcher>::New();  // the executive's echo says nothing new
  writer->GetExecutive()->AddObserver(vtkCommand::ErrorEvent, silencer);
  writer->SetInputData(data);
  writer->SetFileName(tmp.c_str());
  writer->SetDataModeToAppended();
  writer->EncodeAppendedDataOff();
  writer->SetCompressorTypeToLZ4();  // ~5x faster than zlib for ~1.3x the bytes; ParaView reads it
  writer->SetHeaderTypeToUInt64();
  const int ok = writer->Write();
  const unsigned long code = writer->GetErrorCode();
  std::error_code ec;
  if (ok != 1 || code != vtkErrorCode::NoError || !catcher->message.empty()) {
    fs::remove(tmp, ec);
    std::string reason = code != vtkErrorCode::NoError ? vtkErrorCode::GetStringFromErrorCode(code)
                                                       : std::string("vtkXMLWriter::Write failed");
    if (!catcher->message.empty()) reason += " (" + catcher->message + ")";
    fail(path, reason);
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    fail(path, ec.message());
  }
}

vtkSmartPointer<vtkPoints> make_points(const Vec3s& p) {
  auto points = vtkSmartPointer<vtkPoints>::New();
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(static_cast<vtkIdType>(p.size()));
  for (std::size_t k = 0; k < p.size(); ++k) points->SetPoint(static_cast<vtkIdType>(k), p[k].data());
  return points;
}

template <class Array, class T>
vtkSmartPointer<Array> make_array(const char* name, const std::vector<T>& values) {
  auto a = vtkSmartPointer<Array>::New();
  a->SetName(name);
  a->SetNumberOfTuples(static_cast<vtkIdType>(values.size()));
  std::copy(values.begin(), values.end(), a->GetPointer(0));
  return a;
}

vtkSmartPointer<vtkDoubleArray> make_vec3(const char* name, const Vec3s& values) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name);
  a->SetNumberOfComponents(3);
  a->SetNumberOfTuples(static_cast<vtkIdType>(values.size()));
  for (std::size_t k = 0; k < values.size(); ++k) a->SetTypedTuple(static_cast<vtkIdType>(k), values[k].data());
  return a;
}

// A 3x3 tensor per tuple (row-major): ParaView shows it as a tensor (eigenvalues, glyphs).
vtkSmartPointer<vtkDoubleArray> make_tensor(const char* name, const std::vector<std::array<double, 9>>& values) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name);
  a->SetNumberOfComponents(9);
  a->SetNumberOfTuples(static_cast<vtkIdType>(values.size()));
  for (std::size_t k = 0; k < values.size(); ++k) a->SetTypedTuple(static_cast<vtkIdType>(k), values[k].data());
  return a;
}

vtkSmartPointer<vtkDoubleArray> make_quaternion(const char* name, const std::vector<std::array<double, 4>>& values) {
  auto a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name);
  a->SetNumberOfComponents(4);
  static const char* const labels[] = {"w", "x", "y", "z"};  // ParaView's component labels
  for (int c = 0; c < 4; ++c) a->SetComponentName(c, labels[c]);
  a->SetNumberOfTuples(static_cast<vtkIdType>(values.size()));
  for (std::size_t k = 0; k < values.size(); ++k) a->SetTypedTuple(static_cast<vtkIdType>(k), values[k].data());
  return a;
}

// TimeValue is what ParaView shows as the time of a single opened file.
void add_time(vtkDataObject* data, const Frame& frame) {
  data->GetFieldData()->AddArray(make_array<vtkDoubleArray>("TimeValue", std::vector{frame.time}));
  data->GetFieldData()->AddArray(make_array<vtkTypeInt64Array>("step", std::vector{frame.step}));
}

void write_poly(const std::string& path, vtkPolyData* poly) {
  auto writer = vtkSmartPointer<vtkXMLPolyDataWriter>::New();
  write_xml(writer, poly, path);
}

// Value of attribute name="..." inside one XML tag, or false when absent.
bool xml_attribute(const std::string& tag, const std::string& name, std::string& value) {
  const std::string key = " " + name + "=\"";
  const auto start = tag.find(key);
  if (start == std::string::npos) return false;
  const auto end = tag.find('"', start + key.size());
  if (end == std::string::npos) return false;
  value = tag.substr(start + key.size(), end - start - key.size());
  return true;
}

}  // namespace

void write_grains_vtp(const std::string& path, const Frame& frame) {
  const GrainFrame& g = frame.grains;
  const std::size_t n = g.position.size();
  check_size(n, g.id.size(), "id");
  check_size(n, g.radius.size(), "radius");
  check_size(n, g.velocity.size(), "velocity");
  check_size(n, g.angular_velocity.size(), "angular_velocity");
  check_size(n, g.force.size(), "force");
  check_size(n, g.coordination.size(), "coordination");
  check_size(n, g.type.size(), "type");

  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(make_points(g.position));
  auto verts = vtkSmartPointer<vtkCellArray>::New();
  verts->AllocateExact(static_cast<vtkIdType>(n), static_cast<vtkIdType>(n));
  for (vtkIdType k = 0; k < static_cast<vtkIdType>(n); ++k) verts->InsertNextCell(1, &k);
  poly->SetVerts(verts);

  vtkPointData* pd = poly->GetPointData();
  pd->AddArray(make_array<vtkTypeInt64Array>("id", g.id));
  pd->AddArray(make_array<vtkDoubleArray>("radius", g.radius));
  pd->SetVectors(make_vec3("velocity", g.velocity));  // the only active attribute
  pd->AddArray(make_vec3("angular_velocity", g.angular_velocity));
  pd->AddArray(make_vec3("force", g.force));
  pd->AddArray(make_array<vtkTypeInt32Array>("coordination", g.coordination));
  pd->AddArray(make_array<vtkTypeUInt8Array>("type", g.type));
  if (!g.angle.empty()) {
    check_size(n, g.angle.size(), "angle");
    pd->AddArray(make_array<vtkDoubleArray>("angle", g.angle));
  }
  if (!g.orientation.empty()) {
    check_size(n, g.orientation.size(), "orientation");
    pd->AddArray(make_quaternion("orientation", g.orientation));
  }
  if (!g.stress.empty()) {
    check_size(n, g.stress.size(), "stress");
    pd->AddArray(make_tensor("stress", g.stress));
  }
  add_time(poly, frame);
  write_poly(path, poly);
}

void write_box_vtp(const std::string& path, const Frame& frame) {
  const BoxFrame& b = frame.box;
  const std::size_t m = b.a.size();
  check_size(m, b.b.size(), "box.b");
  check_size(m, b.wall.size(), "box.wall");

  Vec3s ends;
  ends.reserve(2 * m);
  auto lines = vtkSmartPointer<vtkCellArray>::New();
  for (std::size_t k = 0; k < m; ++k) {
    ends.push_back(b.a[k]);
    ends.push_back(b.b[k]);
    const vtkIdType ids[2] = {static_cast<vtkIdType>(2 * k), static_cast<vtkIdType>(2 * k + 1)};
    lines->InsertNextCell(2, ids);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(make_points(ends));
  poly->SetLines(lines);
  poly->GetCellData()->AddArray(make_array<vtkTypeInt32Array>("wall", b.wall));
  add_time(poly, frame);
  write_poly(path, poly);
}

void write_contacts_vtp(const std::string& path, const Frame& frame) {
  const ContactFrame& c = frame.contacts;
  const std::size_t m = c.i.size();
  const auto n = static_cast<std::int64_t>(frame.grains.position.size());
  check_size(m, c.j.size(), "contacts.j");
  check_size(m, c.normal_force.size(), "contacts.normal_force");
  check_size(m, c.tangential_force.size(), "contacts.tangential_force");
  check_size(m, c.overlap.size(), "contacts.overlap");
  check_size(m, c.sliding.size(), "contacts.sliding");

  auto lines = vtkSmartPointer<vtkCellArray>::New();
  lines->AllocateExact(static_cast<vtkIdType>(m), static_cast<vtkIdType>(2 * m));
  for (std::size_t k = 0; k < m; ++k) {
    if (c.i[k] < 0 || c.i[k] >= n || c.j[k] < 0 || c.j[k] >= n)
      throw std::invalid_argument("contact " + std::to_string(k) + " refers to a missing grain");
    const vtkIdType ids[2] = {c.i[k], c.j[k]};
    lines->InsertNextCell(2, ids);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(make_points(frame.grains.position));
  poly->SetLines(lines);
  vtkCellData* cd = poly->GetCellData();
  cd->AddArray(make_array<vtkDoubleArray>("normal_force", c.normal_force));
  cd->AddArray(make_array<vtkDoubleArray>("tangential_force", c.tangential_force));
  cd->AddArray(make_array<vtkDoubleArray>("overlap", c.overlap));
  cd->AddArray(make_array<vtkTypeUInt8Array>("sliding", c.sliding));
  const std::pair<const char*, const Vec3s*> vectors[] = {{"force", &c.force},
                                                          {"normal_force_vector", &c.normal_force_vector},
                                                          {"tangential_force_vector", &c.tangential_force_vector},
                                                          {"branch", &c.branch}};
  for (const auto& [name, v] : vectors)
    if (!v->empty()) {
      check_size(m, v->size(), name);
      cd->AddArray(make_vec3(name, *v));
    }
  add_time(poly, frame);
  write_poly(path, poly);
}

void write_wall_contacts_vtp(const std::string& path, const Frame& frame) {
  const WallContactFrame& w = frame.wall_contacts;
  const std::size_t m = w.point.size();
  check_size(m, w.grain.size(), "wall_contacts.grain");
  check_size(m, w.wall.size(), "wall_contacts.wall");
  check_size(m, w.force.size(), "wall_contacts.force");
  check_size(m, w.normal_force.size(), "wall_contacts.normal_force");
  check_size(m, w.tangential_force.size(), "wall_contacts.tangential_force");
  check_size(m, w.overlap.size(), "wall_contacts.overlap");
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(make_points(w.point));
  auto verts = vtkSmartPointer<vtkCellArray>::New();
  verts->AllocateExact(static_cast<vtkIdType>(m), static_cast<vtkIdType>(m));
  for (vtkIdType k = 0; k < static_cast<vtkIdType>(m); ++k) verts->InsertNextCell(1, &k);
  poly->SetVerts(verts);
  vtkPointData* pd = poly->GetPointData();
  pd->AddArray(make_array<vtkTypeInt32Array>("grain", w.grain));
  pd->AddArray(make_array<vtkTypeInt32Array>("wall", w.wall));
  pd->SetVectors(make_vec3("force", w.force));
  pd->AddArray(make_array<vtkDoubleArray>("normal_force", w.normal_force));
  pd->AddArray(make_array<vtkDoubleArray>("tangential_force", w.tangential_force));
  pd->AddArray(make_array<vtkDoubleArray>("overlap", w.overlap));
  add_time(poly, frame);
  write_poly(path, poly);
}

void write_velocity_field_vti(const std::string& path, int nx, int ny, double x0, double y0, double dx, double dy,
                              const std::vector<double>& vx, const std::vector<double>& vy,
                              const std::vector<double>& count) {
  if (nx <= 0 || ny <= 0 || !(dx > 0.0) || !(dy > 0.0))
    throw std::invalid_argument("velocity field needs nx, ny, dx, dy > 0");
  const auto cells = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny);
  check_size(cells, vx.size(), "vx");
  check_size(cells, vy.size(), "vy");
  check_size(cells, count.size(), "count");

  auto image = vtkSmartPointer<vtkImageData>::New();
  image->SetDimensions(nx + 1, ny + 1, 1);  // points on bin corners: nx*ny cells
  image->SetOrigin(x0, y0, 0.0);
  image->SetSpacing(dx, dy, 1.0);
  Vec3s velocity(cells);
  for (std::size_t k = 0; k < cells; ++k) velocity[k] = {vx[k], vy[k], 0.0};
  image->GetCellData()->SetVectors(make_vec3("velocity", velocity));
  image->GetCellData()->AddArray(make_array<vtkDoubleArray>("samples", count));
  auto writer = vtkSmartPointer<vtkXMLImageDataWriter>::New();
  write_xml(writer, image, path);
}

// ---------------------------------------------------------------------------------------------

PvdCollection::PvdCollection(std::string dir, std::string stream_name, std::string extension)
    : dir_(std::move(dir)), name_(std::move(stream_name)), extension_(std::move(extension)) {
  if (name_.empty() || name_.find_first_of("\"<>&/\\ ") != std::string::npos)
    throw std::invalid_argument("bad stream name '" + name_ + "'");
}

std::string PvdCollection::pvd_path() const { return (fs::path(dir_) / (name_ + ".pvd")).string(); }

std::string PvdCollection::add(std::int64_t frame_index, double time) {
  if (!std::isfinite(time)) throw std::invalid_argument("frame time must be finite");
  char number[32];
  std::snprintf(number, sizeof number, "_%06lld", static_cast<long long>(frame_index));
  const std::string rel = name_ + "/" + name_ + number + extension_;
  const fs::path full = fs::path(dir_) / rel;
  std::error_code ec;
  fs::create_directories(full.parent_path(), ec);
  if (ec) fail(full.string(), ec.message());
  pending_.push_back({time, rel});
  return full.string();
}

void PvdCollection::commit() {
  std::vector<Entry> next = committed_;
  for (const Entry& e : pending_) {
    std::erase_if(next, [&](const Entry& old) { return old.file == e.file; });
    next.push_back(e);
  }
  write_pvd_(next);
  committed_ = std::move(next);
  pending_.clear();
}

void PvdCollection::discard_pending() { pending_.clear(); }

void PvdCollection::load_existing() {
  std::ifstream in(pvd_path(), std::ios::binary);
  if (!in) return;  // nothing to resume
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<Entry> loaded;
  for (auto pos = text.find("<DataSet"); pos != std::string::npos; pos = text.find("<DataSet", pos + 1)) {
    const auto end = text.find('>', pos);
    const std::string tag = text.substr(pos, end == std::string::npos ? end : end - pos);
    std::string time, file;
    char* stop = nullptr;
    if (!xml_attribute(tag, "timestep", time) || !xml_attribute(tag, "file", file) ||
        (std::strtod(time.c_str(), &stop), stop == time.c_str()))
      throw std::runtime_error("cannot parse " + pvd_path() + ": bad DataSet entry");
    loaded.push_back({std::strtod(time.c_str(), nullptr), file});
  }
  committed_ = std::move(loaded);
}

void PvdCollection::truncate_after(double time) {
  const auto later = [time](const Entry& e) { return e.time > time; };
  std::erase_if(committed_, later);
  std::erase_if(pending_, later);
  write_pvd_(committed_);
}

void PvdCollection::write_pvd_(const std::vector<Entry>& entries) const {
  std::string text =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      "  <Collection>\n";
  char time[40];
  for (const Entry& e : entries) {
    std::snprintf(time, sizeof time, "%.17g", e.time);
    text += std::string("    <DataSet timestep=\"") + time + "\" group=\"\" part=\"0\" file=\"" + e.file + "\"/>\n";
  }
  text += "  </Collection>\n</VTKFile>\n";
  std::error_code ec;
  fs::create_directories(fs::path(pvd_path()).parent_path(), ec);
  write_file_atomically(pvd_path(), text);
}

// ---------------------------------------------------------------------------------------------

SeriesWriter::SeriesWriter(std::string dir, SeriesOptions options)
    : dir_(std::move(dir)),
      options_(options),
      grains_(dir_, "grains"),
      box_(dir_, "box"),
      contacts_(dir_, "contacts"),
      wall_contacts_(dir_, "wall_contacts") {}

void SeriesWriter::write(const Frame& frame) {
  try {
    write_grains_vtp(grains_.add(frame.step, frame.time), frame);
    if (options_.write_box) write_box_vtp(box_.add(frame.step, frame.time), frame);
    if (options_.write_contacts) {
      write_contacts_vtp(contacts_.add(frame.step, frame.time), frame);
      write_wall_contacts_vtp(wall_contacts_.add(frame.step, frame.time), frame);
    }
  } catch (...) {
    for (PvdCollection* c : {&grains_, &box_, &contacts_, &wall_contacts_}) c->discard_pending();
    throw;
  }
  grains_.commit();
  if (options_.write_box) box_.commit();
  if (options_.write_contacts) {
    contacts_.commit();
    wall_contacts_.commit();
  }
}

void SeriesWriter::resume_after(double time) {
  for (PvdCollection* c : {&grains_, &box_, &contacts_, &wall_contacts_}) {
    c->load_existing();
    c->truncate_after(time);
  }
}

// ---------------------------------------------------------------------------------------------

AsyncSeriesWriter::AsyncSeriesWriter(SeriesWriter writer, std::size_t capacity)
    : writer_(std::move(writer)), capacity_(std::max<std::size_t>(capacity, 1)), thread_([this] { run_(); }) {}

AsyncSeriesWriter::~AsyncSeriesWriter() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  not_empty_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void AsyncSeriesWriter::submit(Frame&& frame) {
  std::unique_lock lock(mutex_);
  if (stopping_) throw std::logic_error("AsyncSeriesWriter::submit after finish");
  not_full_.wait(lock, [this] { return queue_.size() < capacity_ || error_; });
  if (error_) return;  // the writer has failed: drop the frame, finish() reports the error
  queue_.push_back(std::move(frame));
  lock.unlock();
  not_empty_.notify_one();
}

void AsyncSeriesWriter::finish() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  not_empty_.notify_all();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(mutex_);
  if (error_) std::rethrow_exception(error_);
}

std::string AsyncSeriesWriter::error() const {
  std::lock_guard lock(mutex_);
  return error_message_;
}

void AsyncSeriesWriter::run_() {
  for (;;) {
    Frame frame;
    {
      std::unique_lock lock(mutex_);
      not_empty_.wait(lock, [this] { return !queue_.empty() || stopping_; });
      if (queue_.empty()) return;
      frame = std::move(queue_.front());
      queue_.pop_front();
    }
    not_full_.notify_one();
    std::string message;
    std::exception_ptr error;
    try {
      writer_.write(frame);
      continue;
    } catch (const std::exception& e) {
      message = e.what();
      error = std::current_exception();
    } catch (...) {
      message = "unknown error in the series writer";
      error = std::current_exception();
    }
    {
      std::lock_guard lock(mutex_);
      error_ = error;
      error_message_ = message;
      queue_.clear();
      failed_.store(true, std::memory_order_relaxed);
    }
    not_full_.notify_all();
    return;
  }
}

}  // namespace grainflow::io
