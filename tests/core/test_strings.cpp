// core/strings.h: the number formats the program writes.
#include <gtest/gtest.h>

#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "core/strings.h"

namespace {

std::string ostream_text(double v, int digits) {
  std::ostringstream os;
  os << std::setprecision(digits) << v;
  return os.str();
}

TEST(Strings, FormatSignificant) {
  EXPECT_EQ(sw::format_significant(1.0 / 3.0, 3), "0.333");
  EXPECT_EQ(sw::format_significant(1.0 / 3.0, 9), "0.333333333");
  EXPECT_EQ(sw::format_significant(2.5e-05, 9), "2.5e-05");
  EXPECT_EQ(sw::format_significant(123456789012.0, 9), "1.23456789e+11");
  EXPECT_EQ(sw::format_significant(7.0, 9), "7");
  EXPECT_EQ(sw::format_significant(-0.0, 9), "-0");
  EXPECT_EQ(sw::format_significant(std::numeric_limits<double>::infinity(), 9), "inf");
  // the same text as an ostream at that precision (what `sparseworld loss` printed before)
  for (double v : {0.1, 1.0 / 3.0, 73.30012345678, 1e-12, -4.2e7, 0.0})
    for (int d : {1, 6, 9, 17}) EXPECT_EQ(sw::format_significant(v, d), ostream_text(v, d)) << v << " " << d;
}

}  // namespace
