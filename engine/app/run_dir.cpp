#include "engine/app/run_dir.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <random>

#include "engine/core/errors.hpp"

namespace grainflow {
namespace {

namespace fs = std::filesystem;

constexpr const char* lock_name = ".grainflow.lock";
constexpr const char* trash_name = ".grainflow-old";

// What grainflow writes into a run directory.
bool is_run_file(const std::string& name) {
  static const char* const files[] = {"summary.json",    "trace.csv",      "final_state.csv", "config.toml",
                                      "grains.pvd",      "contacts.pvd",   "box.pvd",         "wall_contacts.pvd",
                                      "convection.csv",  "convection.vti", "strobe.csv",      "strobe_field.csv",
                                      "strobe_field.vti"};
  static const char* const folders[] = {"grains", "contacts", "box", "wall_contacts", "failed"};
  for (const char* f : files)
    if (name == f) return true;
  for (const char* f : folders)
    if (name == f) return true;
  // checkpoint-<12 digits>.gfc
  return name.size() == 27 && name.rfind("checkpoint-", 0) == 0 && name.substr(23) == ".gfc" &&
         name.substr(11, 12).find_first_not_of("0123456789") == std::string::npos;
}

}  // namespace

std::string new_run_id() {
  std::random_device rd;
  const std::uint64_t v = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

RunDirectory::RunDirectory(const std::string& dir) : dir_(dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError("cannot create output directory " + dir + ": " + ec.message());
  const std::string lock = dir + "/" + lock_name;
  fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    if (errno == EACCES || errno == EROFS) throw IoError("output directory " + dir + " is not writable");
    throw IoError("cannot create " + lock + ": " + std::strerror(errno));
  }
  // A POSIX record lock on the whole file: F_GETLK names the holder's pid, and the kernel drops
  // the lock when the holder dies (a stale lock never blocks). Nothing is written into the file.
  struct flock fl {};
  fl.l_type = F_WRLCK;
  fl.l_whence = SEEK_SET;
  if (::fcntl(fd_, F_SETLK, &fl) != 0) {
    const int err = errno;
    struct flock who {};
    who.l_type = F_WRLCK;
    who.l_whence = SEEK_SET;
    const bool known = ::fcntl(fd_, F_GETLK, &who) == 0 && who.l_type != F_UNLCK;
    ::close(fd_);
    fd_ = -1;
    if (err == EACCES || err == EAGAIN)
      throw IoError(dir + ": directory in use by pid " + (known ? std::to_string(who.l_pid) : std::string("?")) +
                    " (another grainflow run or resume; wait for it or choose another --out)");
    throw IoError("cannot lock " + lock + ": " + std::strerror(err));
  }
}

RunDirectory::~RunDirectory() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock; the file stays (unlinking it would race)
}

std::vector<std::string> RunDirectory::run_files() const {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    if (is_run_file(name)) out.push_back(name);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void RunDirectory::remove_run_files() {
  const fs::path trash = fs::path(dir_) / trash_name;
  std::error_code ec;
  fs::remove_all(trash, ec);
  fs::create_directory(trash, ec);
  if (ec) throw IoError("cannot create " + trash.string() + ": " + ec.message());
  std::vector<std::string> files = run_files();
  // Checkpoints first: from then on nothing of the old run can be resumed.
  std::stable_partition(files.begin(), files.end(),
                        [](const std::string& f) { return f.rfind("checkpoint-", 0) == 0; });
  for (const auto& f : files) {
    fs::rename(fs::path(dir_) / f, trash / f, ec);
    if (ec) throw IoError("cannot move " + (fs::path(dir_) / f).string() + " out of the way: " + ec.message());
  }
  fs::remove_all(trash, ec);
  if (ec) throw IoError("cannot remove " + trash.string() + ": " + ec.message());
}

void RunDirectory::clean_stray() {
  std::error_code ec;
  fs::remove_all(fs::path(dir_) / trash_name, ec);
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    const std::string name = e.path().filename().string();
    if (name.size() > 4 && name.substr(name.size() - 4) == ".tmp" && is_run_file(name.substr(0, name.size() - 4)))
      fs::remove(e.path(), ec);
  }
}

}  // namespace grainflow
