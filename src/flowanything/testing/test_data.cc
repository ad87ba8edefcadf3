#include "flowanything/testing/test_data.h"

#include "flowanything/util/rng.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace fa::testing {

std::string SharedDataDir() {
  const char* env = std::getenv("FLOWANYTHING_SHARED_DATA");
  if (env && fs::is_directory(env)) return env;
  const fs::path p = fs::path(FA_SOURCE_DIR) / ".." / "shared" / "data";
  return fs::is_directory(p) ? fs::canonical(p).string() : "";
}

std::string MakeTempDir(const std::string& tag) {
  static std::atomic<int> counter{0};
  const fs::path p = fs::temp_directory_path() /
                     ("fa-test-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

cv::Mat2f RandomFlow(int width, int height, double scale, uint64_t seed) {
  Rng rng(seed);
  cv::Mat2f f(height, width);
  for (auto& v : f) v = cv::Vec2f(static_cast<float>(rng.Uniform(-scale, scale)), static_cast<float>(rng.Uniform(-scale, scale)));
  return f;
}

int RunCliBinary(const std::string& args, std::string* err) {
  const std::string err_file = MakeTempDir("stderr") + "/err.txt";
  const std::string cmd = std::string(FA_CLI_PATH) + " " + args + " > /dev/null 2> " + err_file;
  const int status = std::system(cmd.c_str());
  if (err) {
    std::ifstream f(err_file);
    std::stringstream ss;
    ss << f.rdbuf();
    *err = ss.str();
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace fa::testing
