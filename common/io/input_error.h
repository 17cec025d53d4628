#pragma once

#include <stdexcept>
#include <string>

namespace octcal {

/// A file or value given to octcal that it cannot honour. The message names the input (file,
/// field) and says what is wrong with it, ready to be shown to the user as one line.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace octcal
