#pragma once
// Shared by every fuzz target: a target feeds the bytes to one loader and accepts exactly one
// outcome besides success, cpo::InputError (exit 2 in the apps). Anything else - another
// exception, a crash, a sanitizer report, a hang - is a bug that libFuzzer reports.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.hpp"

namespace cpo::fuzz {

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

template <class Body>
int run_one(Body&& body) {
  try {
    body();
  } catch (const cpo::InputError&) {
    // Refused with a message naming the place: the expected outcome for bad input.
  }
  return 0;
}

}  // namespace cpo::fuzz
