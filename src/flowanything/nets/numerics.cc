#include "flowanything/nets/numerics.h"

namespace fa::nets {
namespace {
thread_local bool g_fast = false;
}  // namespace

FastNumericsScope::FastNumericsScope(bool enabled) : previous_(g_fast) { g_fast = enabled; }
FastNumericsScope::~FastNumericsScope() { g_fast = previous_; }
bool FastNumerics() { return g_fast; }

}  // namespace fa::nets
