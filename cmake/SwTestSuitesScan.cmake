# Run by sw_add_gtest_suites (cmake/SwTestSuites.cmake) after a test binary is built: writes one add_test per suite.
# Inputs: EXE, TARGET, OUT, TIMEOUT, SLOW (comma-separated suites), WORKDIR, ENVIRONMENT (;-separated VAR=value).
cmake_policy(VERSION 3.18)
execute_process(COMMAND "${EXE}" --gtest_list_tests OUTPUT_VARIABLE listing ERROR_VARIABLE err RESULT_VARIABLE rc
                WORKING_DIRECTORY "${WORKDIR}" TIMEOUT 120)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${EXE} --gtest_list_tests failed (${rc}): ${err}")
endif()
string(REPLACE "," ";" slow "${SLOW}")
# ENVIRONMENT arrives with its list separators escaped (\;, to survive the command line); as a list again here, so
# that set_tests_properties sets each variable
string(REPLACE "\\;" ";" ENVIRONMENT "${ENVIRONMENT}")
string(REGEX REPLACE "^test_" "" area "${TARGET}")
string(REPLACE "\n" ";" lines "${listing}")
set(body "# written by cmake/SwTestSuitesScan.cmake from ${EXE} --gtest_list_tests\n")
set(count 0)
foreach(line IN LISTS lines)
  # suite lines start in column 0 and end with '.', optionally followed by "  # TypeParam = ..."
  if(line MATCHES "^([^ #][^ ]*)\\.( .*)?$")
    set(suite "${CMAKE_MATCH_1}")
    set(labels "${area}")
    # COST: on a fresh build folder (no CTestCostData.txt yet, as on CI) ctest -j starts the costlier entries
    # first, so the minute-long suites overlap with the short ones instead of finishing alone at the end
    set(cost 1)
    if(suite IN_LIST slow)
      list(APPEND labels slow)
      set(cost 100)
    endif()
    set(name "${TARGET}:${suite}")
    string(APPEND body "add_test([==[${name}]==] [==[${EXE}]==] [==[--gtest_filter=${suite}.*]==] --gtest_color=no)\n")
    string(APPEND body "set_tests_properties([==[${name}]==] PROPERTIES WORKING_DIRECTORY [==[${WORKDIR}]==] "
                       "TIMEOUT ${TIMEOUT} LABELS [==[${labels}]==] COST ${cost} ENVIRONMENT [==[${ENVIRONMENT}]==])\n")
    math(EXPR count "${count} + 1")
  endif()
endforeach()
if(count EQUAL 0)
  message(FATAL_ERROR "${EXE} --gtest_list_tests listed no test suites")
endif()
file(WRITE "${OUT}" "${body}")
