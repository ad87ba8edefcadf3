// BatchLoader (training_data.h): worker threads take (step, slot) units in order, at most `prefetch`
// steps ahead of the consumer; Next() hands out complete batches in step order.
#include <condition_variable>
#include <exception>
#include <map>
#include <mutex>
#include <thread>

#include "flowanything/train/training_data.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa::train {

struct BatchLoader::State {
  TrainingData data;  // shares the listing with the caller's
  int64_t first_step = 0;
  int global_batch = 1, slot_begin = 0, slots = 1, prefetch = 1;

  struct Pending {
    std::vector<TrainSample> samples;
    std::vector<std::vector<std::string>> skipped;  // per slot
    std::vector<std::exception_ptr> errors;         // per slot
    int done = 0;
  };
  std::mutex mutex;
  std::condition_variable work_cv, ready_cv;
  bool stop = false;
  int64_t next_unit = 0;  // unit u: step first_step + u / slots, slot u % slots
  int64_t next_step = 0;  // the step Next() returns next
  std::map<int64_t, Pending> pending;
  std::vector<std::thread> threads;

  explicit State(const TrainingData& d) : data(d) {}

  void Work() {
    const ScopedThreadCount one(1);  // W workers use W cores
    std::unique_lock<std::mutex> lock(mutex);
    while (!stop) {
      const int64_t step = first_step + next_unit / slots;
      if (step >= next_step + prefetch) {
        work_cv.wait(lock);
        continue;
      }
      const int slot = static_cast<int>(next_unit % slots);
      ++next_unit;
      if (slot == 0) {
        Pending& p = pending[step];
        p.samples.resize(static_cast<size_t>(slots));
        p.skipped.resize(static_cast<size_t>(slots));
        p.errors.resize(static_cast<size_t>(slots));
      }
      lock.unlock();
      TrainSample sample;
      std::vector<std::string> skipped;
      std::exception_ptr error;
      try {
        sample = data.Load(step * global_batch + slot_begin + slot, &skipped);
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      Pending& p = pending[step];
      p.samples[static_cast<size_t>(slot)] = std::move(sample);
      p.skipped[static_cast<size_t>(slot)] = std::move(skipped);
      p.errors[static_cast<size_t>(slot)] = error;
      if (++p.done == slots) ready_cv.notify_all();
    }
  }
};

BatchLoader::BatchLoader(const TrainingData& data, int64_t first_step, int global_batch, int slot_begin, int slots,
                         int workers, int prefetch)
    : state_(std::make_unique<State>(data)) {
  if (first_step < 0) throw Error("BatchLoader: first_step must be >= 0");
  if (global_batch < 1 || slots < 1 || slot_begin < 0 || slot_begin + slots > global_batch)
    throw Error("BatchLoader: slots [" + std::to_string(slot_begin) + ", " + std::to_string(slot_begin + slots) +
                ") do not fit a global batch of " + std::to_string(global_batch));
  if (workers < 1) throw OptionError("workers", ": must be >= 1");
  if (prefetch < 1) throw Error("BatchLoader: prefetch must be >= 1");
  State& s = *state_;
  s.first_step = first_step;
  s.next_step = first_step;
  s.global_batch = global_batch;
  s.slot_begin = slot_begin;
  s.slots = slots;
  s.prefetch = prefetch;
  s.threads = StartThreads(workers, [&s] { s.Work(); });  // fewer when no thread can be spared
  if (s.threads.empty()) throw Error("BatchLoader: cannot start a data-loading thread (out of memory or threads)");
}

BatchLoader::~BatchLoader() {
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    state_->stop = true;
  }
  state_->work_cv.notify_all();
  state_->ready_cv.notify_all();
  for (std::thread& t : state_->threads) t.join();
}

Batch BatchLoader::Next() {
  State& s = *state_;
  std::unique_lock<std::mutex> lock(s.mutex);
  const int64_t step = s.next_step;
  s.ready_cv.wait(lock, [&] {
    const auto it = s.pending.find(step);
    return it != s.pending.end() && it->second.done == s.slots;
  });
  State::Pending p = std::move(s.pending[step]);
  s.pending.erase(step);
  ++s.next_step;
  lock.unlock();
  s.work_cv.notify_all();
  for (const std::exception_ptr& e : p.errors)
    if (e) std::rethrow_exception(e);
  Batch b;
  b.step = step;
  b.samples = std::move(p.samples);
  for (std::vector<std::string>& v : p.skipped)
    for (std::string& m : v) b.skipped.push_back(std::move(m));
  return b;
}

}  // namespace fa::train
