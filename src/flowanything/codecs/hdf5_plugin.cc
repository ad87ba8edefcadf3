// libflowanything_hdf5.so: Spring .flo5 flow files (HDF5). HDF5 links curl, Kerberos, GnuTLS and
// more; kept in a plugin opened on first use so that other commands start without them.
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <mutex>
#include <string>

#include "flowanything/io/flow_formats.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

bool AbsurdSize(int64_t w, int64_t h) {
  return w <= 0 || h <= 0 || w > 100000 || h > 100000 || w * h > (int64_t{1} << 28);
}

}  // namespace

namespace {

// The Debian HDF5 build is not thread-safe: one call at a time.
std::mutex& Hdf5Mutex() {
  static std::mutex m;
  return m;
}

// Closes an HDF5 handle on scope exit.
class H5Id {
 public:
  H5Id(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~H5Id() {
    if (id_ >= 0) close_(id_);
  }
  H5Id(const H5Id&) = delete;
  H5Id& operator=(const H5Id&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

void QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

}  // namespace

namespace {

// The HDF5 read itself (caller holds the mutex in this process, or is the reader child).
cv::Mat2f ReadFlo5InProcess(const std::string& path) {
  QuietHdf5();
  if (H5Fis_hdf5(path.c_str()) <= 0) throw FileError(path, "not an HDF5 file (.flo5 is HDF5 with a dataset 'flow')");
  H5Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.ok()) throw FileError(path, "cannot open HDF5 file (truncated or corrupt)");
  if (H5Lexists(file.get(), "flow", H5P_DEFAULT) <= 0) throw FileError(path, "HDF5 file has no dataset 'flow'");
  H5Id ds(H5Dopen2(file.get(), "flow", H5P_DEFAULT), H5Dclose);
  if (!ds.ok()) throw FileError(path, "cannot open dataset 'flow'");
  H5Id type(H5Dget_type(ds.get()), H5Tclose);
  if (!type.ok() || H5Tget_class(type.get()) != H5T_FLOAT) throw FileError(path, "dataset 'flow' is not floating point");
  H5Id space(H5Dget_space(ds.get()), H5Sclose);
  if (!space.ok()) throw FileError(path, "cannot read the shape of dataset 'flow'");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  hsize_t dims[3] = {0, 0, 0};
  if (rank != 3 || H5Sget_simple_extent_dims(space.get(), dims, nullptr) != 3 || dims[2] != 2)
    throw FileError(path, "dataset 'flow' must have shape H x W x 2 (rank " + std::to_string(rank) + ")");
  if (dims[0] > 100000 || dims[1] > 100000 || AbsurdSize(static_cast<int64_t>(dims[1]), static_cast<int64_t>(dims[0])))
    throw FileError(path, "absurd dataset 'flow' dimensions");
  cv::Mat2f flow(static_cast<int>(dims[0]), static_cast<int>(dims[1]));
  if (H5Dread(ds.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, flow.data) < 0)
    throw FileError(path, "cannot read dataset 'flow' (truncated or corrupt data)");
  return flow;
}

bool WriteAll(int fd, const void* data, size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

bool ReadAll(int fd, void* data, size_t n) {
  char* p = static_cast<char*>(data);
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<size_t>(r);
  }
  return true;
}

}  // namespace

// HDF5 1.10 trusts its metadata: a .flo5 with a corrupted B-tree or chunk index can crash it. So
// the file is parsed in a forked child that sends back either the flow or its error message; a
// child that dies means a corrupt file, reported as an error like any other.
cv::Mat2f Flo5Read(const std::string& path) {
  std::lock_guard<std::mutex> lock(Hdf5Mutex());
  H5open();  // initialise the library once here rather than in every child
  int fds[2];
  if (::pipe(fds) != 0) return ReadFlo5InProcess(path);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return ReadFlo5InProcess(path);
  }
  if (pid == 0) {  // the child: read, send, _exit (no destructors or atexit handlers of the parent)
    ::close(fds[0]);
    int32_t header[3] = {0, 0, 0};  // {rows, cols, 0} or {-1, message length, 0}
    try {
      const cv::Mat2f flow = ReadFlo5InProcess(path);
      header[0] = flow.rows;
      header[1] = flow.cols;
      const bool ok = WriteAll(fds[1], header, sizeof header) && WriteAll(fds[1], flow.data, flow.total() * 8);
      ::_exit(ok ? 0 : 2);
    } catch (const std::exception& e) {
      const std::string m = e.what();
      header[0] = -1;
      header[1] = static_cast<int32_t>(m.size());
      const bool ok = WriteAll(fds[1], header, sizeof header) && WriteAll(fds[1], m.data(), m.size());
      ::_exit(ok ? 0 : 2);
    }
  }
  ::close(fds[1]);
  int32_t header[3] = {0, 0, 0};
  cv::Mat2f flow;
  std::string message;
  bool ok = ReadAll(fds[0], header, sizeof header);
  if (ok && header[0] == -1 && header[1] >= 0 && header[1] < 4096) {
    message.resize(static_cast<size_t>(header[1]));
    ok = ReadAll(fds[0], message.data(), message.size());
  } else if (ok && header[0] > 0 && header[1] > 0 && !AbsurdSize(header[1], header[0])) {
    flow.create(header[0], header[1]);
    ok = ReadAll(fds[0], flow.data, flow.total() * 8);
  } else {
    ok = false;
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!ok || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw FileError(path, "corrupt HDF5 file (the HDF5 library failed on its metadata)");
  if (header[0] == -1) throw message.empty() ? FileError(path, "cannot read .flo5") : Error(message);
  return flow;
}

void Flo5Write(const std::string& path, const cv::Mat2f& data) {
  std::lock_guard<std::mutex> lock(Hdf5Mutex());
  QuietHdf5();
  H5Id file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!file.ok()) throw FileError(path, "cannot write HDF5 file");
  const hsize_t dims[3] = {static_cast<hsize_t>(data.rows), static_cast<hsize_t>(data.cols), 2};
  const hsize_t chunk[3] = {std::min<hsize_t>(dims[0], 256), std::min<hsize_t>(dims[1], 256), 2};
  H5Id space(H5Screate_simple(3, dims, nullptr), H5Sclose);
  H5Id props(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (!space.ok() || !props.ok() || H5Pset_chunk(props.get(), 3, chunk) < 0 || H5Pset_deflate(props.get(), 5) < 0)
    throw FileError(path, "cannot set up the HDF5 dataset");
  H5Id ds(H5Dcreate2(file.get(), "flow", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, props.get(), H5P_DEFAULT), H5Dclose);
  if (!ds.ok() || H5Dwrite(ds.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data) < 0)
    throw FileError(path, "cannot write dataset 'flow' (disk full?)");
}


namespace {

bool Read(const std::string& path, cv::Mat2f* flow, std::string* error) {
  try {
    *flow = Flo5Read(path);
    return true;
  } catch (const std::exception& e) {
    *error = e.what();
    return false;
  }
}

bool Write(const std::string& path, const cv::Mat2f& data, std::string* error) {
  try {
    Flo5Write(path, data);
    return true;
  } catch (const std::exception& e) {
    *error = e.what();
    return false;
  }
}

}  // namespace
}  // namespace fa

extern "C" __attribute__((visibility("default"))) const fa::Hdf5PluginApi* fa_hdf5_plugin_api() {
  static const fa::Hdf5PluginApi api = [] {
    fa::Hdf5PluginApi a;
    a.read = &fa::Read;
    a.write = &fa::Write;
    return a;
  }();
  return &api;
}
