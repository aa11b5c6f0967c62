// VTK XML output of frames for ParaView: grains/box/contacts .vtp files, .pvd time series,
// a background writer thread, and the binned velocity field (.vti) of the convection study.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "engine/io/vtk/frame.hpp"

namespace grainflow::io {

// Each writer writes path + ".tmp" (binary appended, ZLib) and renames it to path; it throws
// std::runtime_error("cannot write <path>: <reason>") on failure and std::invalid_argument
// when the frame's arrays have inconsistent sizes.
void write_grains_vtp(const std::string& path, const Frame& frame);
void write_box_vtp(const std::string& path, const Frame& frame);
void write_contacts_vtp(const std::string& path, const Frame& frame);
// Grain-wall contacts as vertices at the contact points (force vector, wall id).
void write_wall_contacts_vtp(const std::string& path, const Frame& frame);

// nx*ny bins as CELL data of a vtkImageData: bin (ix, iy) = [x0+ix*dx, x0+(ix+1)*dx) x [...],
// stored at index ix + nx*iy. vx, vy are the (already averaged) bin velocities, count the samples.
void write_velocity_field_vti(const std::string& path, int nx, int ny, double x0, double y0, double dx, double dy,
                              const std::vector<double>& vx, const std::vector<double>& vy,
                              const std::vector<double>& count);

// One ParaView .pvd collection dir/<stream>.pvd; frame k is dir/<stream>/<stream>_00000k.vtp.
class PvdCollection {
 public:
  PvdCollection(std::string dir, std::string stream_name, std::string extension = ".vtp");

  // Path for the file of a new frame (creates dir/<stream>/); listed only after commit().
  std::string add(std::int64_t frame_index, double time);
  // Lists all pending frames and atomically rewrites the .pvd (tmp, fsync, rename).
  void commit();
  // Forgets frames added since the last commit (e.g. after a failed write).
  void discard_pending();
  // Reads an existing .pvd (if any) so that a resumed run appends to it.
  void load_existing();
  // Drops frames with time > t and rewrites the .pvd (resume from a checkpoint at time t).
  void truncate_after(double time);

  std::size_t size() const { return committed_.size(); }
  std::string pvd_path() const;

 private:
  struct Entry {
    double time;
    std::string file;  // relative to dir_
  };
  void write_pvd_(const std::vector<Entry>& entries) const;

  std::string dir_;
  std::string name_;
  std::string extension_;
  std::vector<Entry> committed_;
  std::vector<Entry> pending_;
};

struct SeriesOptions {
  bool write_box = true;
  bool write_contacts = true;
};

// grains.pvd, box.pvd, contacts.pvd, wall_contacts.pvd in one output directory; frame files
// named by Frame::step.
class SeriesWriter {
 public:
  explicit SeriesWriter(std::string dir, SeriesOptions options = {});

  // Writes the frame's files, then commits the collections (none is committed on failure).
  void write(const Frame& frame);
  // load_existing() + truncate_after(time) on every collection.
  void resume_after(double time);

  const PvdCollection& grains() const { return grains_; }

 private:
  std::string dir_;
  SeriesOptions options_;
  PvdCollection grains_, box_, contacts_, wall_contacts_;
};

// A SeriesWriter on one background thread fed through a bounded queue. After the first error
// the thread stops writing and submit() drops frames; finish() rethrows that error.
class AsyncSeriesWriter {
 public:
  explicit AsyncSeriesWriter(SeriesWriter writer, std::size_t capacity = 2);
  ~AsyncSeriesWriter();  // joins the thread, never throws
  AsyncSeriesWriter(const AsyncSeriesWriter&) = delete;
  AsyncSeriesWriter& operator=(const AsyncSeriesWriter&) = delete;

  void submit(Frame&& frame);  // blocks only while the queue is full
  void finish();               // waits for all frames; rethrows the writer's first exception
  bool failed() const { return failed_.load(std::memory_order_relaxed); }
  std::string error() const;

 private:
  void run_();

  SeriesWriter writer_;
  std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable not_empty_, not_full_;
  std::deque<Frame> queue_;
  bool stopping_ = false;
  std::exception_ptr error_;
  std::string error_message_;
  std::atomic<bool> failed_{false};
  std::thread thread_;  // last: started after everything else is initialised
};

}  // namespace grainflow::io
