// A run directory belongs to one run: the lock that keeps a second process out, the files a
// run writes (to refuse mixing two runs, and for --overwrite), stray temporaries, the run id.
#pragma once

#include <string>
#include <vector>

namespace grainflow {

// A new random run id: 16 hex digits (in summary.json, trace.csv's first line, checkpoints).
std::string new_run_id();

class RunDirectory {
 public:
  // Creates DIR when missing and takes its lock (a POSIX lock on DIR/.grainflow.lock, held
  // until destruction; the kernel drops it when the process dies, so a stale lock never blocks).
  // Throws IoError (exit 4) "DIR: directory in use by pid N" when another process holds it.
  explicit RunDirectory(const std::string& dir);
  ~RunDirectory();
  RunDirectory(const RunDirectory&) = delete;
  RunDirectory& operator=(const RunDirectory&) = delete;

  const std::string& path() const { return dir_; }
  // The files and folders of a grainflow run present in DIR (names relative to DIR).
  std::vector<std::string> run_files() const;
  // --overwrite: moves the old run's files into DIR/.grainflow-old (checkpoints first, so that
  // a crash leaves either the old run or no resumable one), then removes that folder.
  void remove_run_files();
  // Removes *.tmp left by a killed writer (ours only: names of grainflow's files) and a
  // leftover .grainflow-old folder.
  void clean_stray();

 private:
  std::string dir_;
  int fd_ = -1;
};

}  // namespace grainflow
