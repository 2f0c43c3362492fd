/// @file error_of.hpp
/// Test support: the message of the smarttaxi::Error a call throws, for tests that check what a
/// refused input says. Header-only (see csv.hpp).
#pragma once

#include <string>

#include "smarttaxi/error.hpp"

namespace smarttaxi::test {

/// The message of the smarttaxi::Error that `f()` throws ("" if it throws none; any other
/// exception passes through).
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace smarttaxi::test
