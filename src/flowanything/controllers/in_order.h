#pragma once
// Hands items on in a given order of keys, whatever order they arrive in: the sinks' manifest
// lines and tar members. Behind one missing item at most max_held wait; past that, everything
// waiting goes on at once and those keys' turns are skipped later (a held item is work redone
// after a kill, so the loss stays bounded).
#include <cstddef>
#include <map>
#include <optional>
#include <set>
#include <utility>
#include <vector>

namespace fa {

template <class T>
class InOrder {
 public:
  InOrder(std::vector<long> order, size_t max_held) : order_(std::move(order)), max_held_(max_held) {}

  // Item `key` arrives (nullopt: it will not come); emit(key, T&) is called for each item now due.
  // An item is forgotten only after emit returns, so a throwing emit leaves it waiting.
  template <class Emit>
  void Add(long key, std::optional<T> item, Emit&& emit) {
    held_[key] = std::move(item);
    while (next_ < order_.size()) {
      if (early_.erase(order_[next_])) {  // handed on out of order already
        ++next_;
        continue;
      }
      const auto it = held_.find(order_[next_]);
      if (it == held_.end()) break;
      if (it->second) emit(it->first, *it->second);
      held_.erase(it);
      ++next_;
    }
    if (held_.size() > max_held_) {
      for (auto& [k, v] : held_) {
        if (v) emit(k, *v);
        early_.insert(k);
      }
      held_.clear();
    }
  }
  // Everything waiting, in key order (the run ends, or nothing more can come).
  template <class Emit>
  void ReleaseAll(Emit&& emit) {
    for (auto& [k, v] : held_)
      if (v) emit(k, *v);
    held_.clear();
  }
  void Drop() { held_.clear(); }

 private:
  std::vector<long> order_;
  size_t next_ = 0;  // order_[next_] is the next key due
  size_t max_held_;
  std::map<long, std::optional<T>> held_;  // arrived, waiting for earlier keys
  std::set<long> early_;                   // handed on before their turn
};

}  // namespace fa
