#include "flowanything/util/progress.h"

#include <unistd.h>

#include <cstdio>
#include <exception>

namespace fa {

ProgressBar::ProgressBar(long total, std::string unit, bool quiet)
    : total_(total), unit_(std::move(unit)), quiet_(quiet), tty_(isatty(2)), t0_(std::chrono::steady_clock::now()) {
  if (quiet_) return;
  try {
    thread_ = std::thread([this] { Loop(); });
  } catch (const std::exception&) {  // no thread to spare (address-space or process limit): no progress lines
  }
}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Finish() {
  {
    std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) {
    thread_.join();
    Print(true);
  }
}

void ProgressBar::Loop() {
  std::unique_lock<std::mutex> lock(m_);
  while (!cv_.wait_for(lock, std::chrono::milliseconds(tty_ ? 250 : 10000), [this] { return stop_; })) Print(false);
}

void ProgressBar::Print(bool last) {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  const long d = done_, total = total_;
  const double rate = s > 0 ? d / s : 0;
  const double eta = rate > 0 ? (total - d) / rate : 0;
  char line[200];
  if (tty_) {
    const int width = 30, filled = total ? static_cast<int>(width * std::min(d, total) / total) : width;
    std::string bar(filled, '=');
    bar.resize(width, ' ');
    std::snprintf(line, sizeof line, "\r[%s] %ld/%ld  %.1f %s/s  ETA %.0f s   ", bar.c_str(), d, total, rate, unit_.c_str(), eta);
    std::fputs(line, stderr);
    if (last) std::fputs("\n", stderr);
  } else {
    std::snprintf(line, sizeof line, "progress: %ld/%ld %s, %.1f %s/s, ETA %.0f s\n", d, total, unit_.c_str(), rate,
                  unit_.c_str(), eta);
    std::fputs(line, stderr);
  }
  std::fflush(stderr);
}

}  // namespace fa
