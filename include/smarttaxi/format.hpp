/// @file format.hpp
/// Text forms shared by every CSV the tool writes, matching the conformance files.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace smarttaxi {

/// Python's `repr(float)`: shortest round-trip digits, `1.0` not `1`, scientific below 1e-4
/// and from 1e16 on (`1e-05`, `1e+16`), `inf`, `-inf`, `nan`.
std::string python_float_repr(double x);

/// A number as the CSV files write it: integral values as integers (`-1`, `20`), others in
/// Python's shortest round-trip form.
std::string number_repr(double x);

/// `text` with every byte but ASCII letters, digits and those in `keep` written as %XX (RFC 3986's
/// percent-encoding): a file: URI of a path (keep "/-._~"), a file name of any text (keep "-._").
std::string percent_encoded(std::string_view text, std::string_view keep);

/// One CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180: a quote
/// doubled), as pandas reads it back.
std::string csv_field(std::string_view s);

/// Input quoted in an error message: escaped (a control character or a line break shown as
/// \n, so the message stays one line) and cut after `max` bytes with its size said, so a 10 MB
/// line is not echoed whole.
std::string quoted_input(std::string_view text, std::size_t max = 40);

/// Six 0/1 characters, action 0 first (as `info["action_mask"]` in the conformance files).
std::string mask_string(std::uint8_t mask, int num_actions = 6);

}  // namespace smarttaxi
