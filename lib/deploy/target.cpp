#include "deploy/target.hpp"

#include <chrono>

namespace cpo::deploy {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace cpo::deploy
