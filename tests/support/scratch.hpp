/// @file scratch.hpp
/// Test support: a fresh scratch folder per test, removed with everything in it at scope exit.
/// Header-only, as the rest of tests/support.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>

namespace smarttaxi::test {

/// A new folder `<$TMPDIR or /tmp>/<prefix>-XXXXXX` (mkdtemp), removed at destruction. Throws
/// std::runtime_error if it cannot be made.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& prefix = "smarttaxi-test") {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/" + prefix + "-XXXXXX";
    if (mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + templ);
    path_ = templ;
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace smarttaxi::test
