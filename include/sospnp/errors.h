// Errors of the sospnp C++ API.
#pragma once

#include <stdexcept>

namespace sospnp {

// Thrown for input that no solver should see (wrong sizes, NaN, singular K, bad camera
// parameters, ...). The message names the argument and the problem.
class InvalidInput : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace sospnp
