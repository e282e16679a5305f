#include <gtest/gtest.h>

#include "core/log.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  sw::log::init("warn");
  return RUN_ALL_TESTS();
}
