// The error a command reports as bad usage (exit code 2, with a pointer to --help): a
// flag or a file named on the command line that cannot be used. Thrown by the option
// parser, the output checks and the endpoint checks; main catches it.
#pragma once

#include <stdexcept>

namespace lumenfarm {

class UsageError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

}  // namespace lumenfarm
