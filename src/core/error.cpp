#include "smarttaxi/error.hpp"

#include <fmt/format.h>

namespace smarttaxi {

void fail_check(const char* cond, const char* file, int line) {
  throw InternalError(fmt::format("internal check failed: {} ({}:{})", cond, file, line));
}

}  // namespace smarttaxi
