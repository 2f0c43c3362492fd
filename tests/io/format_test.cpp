// python_float_repr against Python's own repr (the expected strings were produced by CPython
// 3.11's repr(float) and are Python's behaviour, not ours), number_repr and mask_string.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "smarttaxi/format.hpp"
#include "support/csv.hpp"

namespace smarttaxi {
namespace {

struct ReprCase {
  double value;
  const char* python;
};

TEST(Format, PythonFloatReprMatchesCPython) {
  const double inf = std::numeric_limits<double>::infinity();
  const ReprCase cases[] = {
      {1.0, "1.0"},
      {0.1, "0.1"},
      {0.09999999999999998, "0.09999999999999998"},
      {(1 - 0.8) / 2, "0.09999999999999998"},
      {1e-05, "1e-05"},
      {0.0001, "0.0001"},
      {9.999999999999999e-05, "9.999999999999999e-05"},
      {0.00012345, "0.00012345"},
      {0.000012345, "1.2345e-05"},
      {0.001, "0.001"},
      {1e16, "1e+16"},
      {1e15, "1000000000000000.0"},
      {9999999999999998.0, "9999999999999998.0"},
      {9007199254740992.0, "9007199254740992.0"},
      {1234567890123456.7, "1234567890123456.8"},
      {12345678901234567.0, "1.2345678901234568e+16"},
      {123456789012345680.0, "1.2345678901234568e+17"},
      {1e22, "1e+22"},
      {1e23, "1e+23"},
      {1e100, "1e+100"},
      {-0.5, "-0.5"},
      {1.5, "1.5"},
      {-20.0, "-20.0"},
      {100.0, "100.0"},
      {123.456, "123.456"},
      {0.0, "0.0"},
      {-0.0, "-0.0"},
      {0.2, "0.2"},
      {0.3, "0.3"},
      {0.7, "0.7"},
      {0.8, "0.8"},
      {0.1 + 0.2, "0.30000000000000004"},
      {1.0 / 3.0, "0.3333333333333333"},
      {2.0 / 3.0, "0.6666666666666666"},
      {1.0 / 300.0, "0.0033333333333333335"},
      {0.9999999999999961, "0.9999999999999961"},
      {3.141592653589793, "3.141592653589793"},
      {2.5e-300, "2.5e-300"},
      {-1e-300, "-1e-300"},
      {-1e-07, "-1e-07"},
      {5e-324, "5e-324"},
      {1.5e-323, "1.5e-323"},
      {1.7976931348623157e+308, "1.7976931348623157e+308"},
      {2.2250738585072014e-308, "2.2250738585072014e-308"},
      {inf, "inf"},
      {-inf, "-inf"},
      {std::numeric_limits<double>::quiet_NaN(), "nan"},
      {-std::numeric_limits<double>::quiet_NaN(), "nan"},
  };
  for (const ReprCase& c : cases) {
    EXPECT_EQ(python_float_repr(c.value), c.python) << c.python;
    if (std::isfinite(c.value)) {
      // Round trip: the text parses back to the same double.
      EXPECT_EQ(test::parse_double(python_float_repr(c.value)), c.value) << c.python;
    }
  }
}

TEST(Format, NumberReprWritesIntegralValuesAsIntegers) {
  EXPECT_EQ(number_repr(-1), "-1");
  EXPECT_EQ(number_repr(20), "20");
  EXPECT_EQ(number_repr(-10), "-10");
  EXPECT_EQ(number_repr(0), "0");
  EXPECT_EQ(number_repr(-0.0), "0");
  EXPECT_EQ(number_repr(1e14), "100000000000000");
  EXPECT_EQ(number_repr(0.5), "0.5");
  EXPECT_EQ(number_repr(-2.75), "-2.75");
  EXPECT_EQ(number_repr(0.1), "0.1");
  EXPECT_EQ(number_repr(1e20), "1e+20");
  EXPECT_EQ(number_repr(std::numeric_limits<double>::infinity()), "inf");
  EXPECT_EQ(number_repr(std::numeric_limits<double>::quiet_NaN()), "nan");
}

TEST(Format, MaskString) {
  EXPECT_EQ(mask_string(0), "000000");
  EXPECT_EQ(mask_string(0x3F), "111111");
  EXPECT_EQ(mask_string(0b000011), "110000");  // action 0 first
  EXPECT_EQ(mask_string(0b100000), "000001");
  EXPECT_EQ(mask_string(0b010100), "001010");
  EXPECT_EQ(mask_string(0b101, 3), "101");
}

}  // namespace
}  // namespace smarttaxi
