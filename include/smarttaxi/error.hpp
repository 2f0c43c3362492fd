/// @file error.hpp
/// The two kinds of error in Smart Taxi: bad input from a user (smarttaxi::Error, caught at the
/// CLI boundary and turned into one line and a non-zero exit) and a broken internal contract
/// (SMARTTAXI_CHECK, which names file, line and the failed condition).
#pragma once

#include <stdexcept>
#include <string>

namespace smarttaxi {

/// Bad input from a user: a flag, a file, an action id, a config value. The message is always
/// one line: line breaks and other control characters in it (quoted from a bad file, say) are
/// written as escapes (`\n`, `\r`, `\t`, `\xNN`).
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what);
  explicit Error(const char* what) : Error(std::string(what)) {}
};

/// A broken internal contract (a bug in Smart Taxi, not in the input).
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

[[noreturn]] void fail_check(const char* cond, const char* file, int line);

}  // namespace smarttaxi

/// Assert-style check of an internal contract; active in every build type.
#define SMARTTAXI_CHECK(cond) \
  ((cond) ? static_cast<void>(0) : ::smarttaxi::fail_check(#cond, __FILE__, __LINE__))
