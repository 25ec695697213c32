#pragma once
/// The InputError a piece of code throws, for tests that check what it names.
#include <gtest/gtest.h>

#include "core/error.hpp"

namespace cpo::test {

/// Runs `body`, which must throw InputError, and returns it (fails the test when it throws none).
template <typename Body>
InputError input_error_of(Body&& body) {
  try {
    body();
  } catch (const InputError& error) {
    return error;
  }
  ADD_FAILURE() << "no InputError";
  return InputError("", "", "");
}

}  // namespace cpo::test
