# One CTest entry per GoogleTest test suite (docs/development.md, "Tests and the real-data fixtures").
#
#   sw_add_gtest_suites(<target> [TIMEOUT <s>] [SLOW <suite>...] [ENVIRONMENT <VAR=value>...])
#
# After <target> is built, its suites are listed (--gtest_list_tests) and each becomes a test named
# "<target>:<Suite>" that runs "<target> --gtest_filter=<Suite>.*", so ctest names the suite that failed and runs
# suites of different binaries side by side (ctest -j). Every entry gets the label of its area (<target> without
# "test_") and the timeout; the suites named after SLOW also get the label "slow" (ctest -LE slow leaves them out).
set(_sw_suites_scan "${CMAKE_CURRENT_LIST_DIR}/SwTestSuitesScan.cmake")

function(sw_add_gtest_suites target)
  cmake_parse_arguments(A "" "TIMEOUT" "SLOW;ENVIRONMENT" ${ARGN})
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 600)
  endif()
  set(list_file "${CMAKE_CURRENT_BINARY_DIR}/${target}_suites.cmake")
  set(include_file "${CMAKE_CURRENT_BINARY_DIR}/${target}_include.cmake")
  string(REPLACE ";" "," slow "${A_SLOW}")
  string(REPLACE ";" "\\;" env "${A_ENVIRONMENT}")
  add_custom_command(TARGET ${target} POST_BUILD
    COMMAND "${CMAKE_COMMAND}" "-DEXE=$<TARGET_FILE:${target}>" "-DTARGET=${target}" "-DOUT=${list_file}"
            "-DTIMEOUT=${A_TIMEOUT}" "-DSLOW=${slow}" "-DWORKDIR=${CMAKE_BINARY_DIR}" "-DENVIRONMENT=${env}"
            -P "${_sw_suites_scan}"
    BYPRODUCTS "${list_file}"
    COMMENT "Listing the test suites of ${target}"
    VERBATIM)
  # before the first build the list does not exist: one entry says so instead of ctest finding no tests
  file(WRITE "${include_file}"
       "if(EXISTS \"${list_file}\")\n  include(\"${list_file}\")\nelse()\n"
       "  add_test([==[${target}:NOT_BUILT (build ${target} first)]==] \"${CMAKE_COMMAND}\" -E false)\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${include_file}")
endfunction()
