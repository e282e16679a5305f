# The libraries of an offline dependency prefix (scripts/pack_offline_deps.sh: headers + static libraries) as
# the imported targets the Debian packages' CMake files would define. Used by SwDependencies.cmake on an
# air-gapped host and by an installed SparseWorldConfig.cmake that was built that way.
function(sw_offline_targets d)
  foreach(lib yaml-cpp jpeg png16 z gtest)
    if(NOT EXISTS "${d}/lib/lib${lib}.a")
      message(FATAL_ERROR "SW_OFFLINE_DEPS=${d} lacks lib/lib${lib}.a; re-run scripts/pack_offline_deps.sh")
    endif()
  endforeach()
  if(NOT TARGET yaml-cpp)
    add_library(yaml-cpp STATIC IMPORTED GLOBAL)
    set_target_properties(yaml-cpp PROPERTIES IMPORTED_LOCATION "${d}/lib/libyaml-cpp.a"
                          INTERFACE_INCLUDE_DIRECTORIES "${d}/include")
  endif()
  if(NOT TARGET ZLIB::ZLIB)
    add_library(ZLIB::ZLIB STATIC IMPORTED GLOBAL)
    set_target_properties(ZLIB::ZLIB PROPERTIES IMPORTED_LOCATION "${d}/lib/libz.a"
                          INTERFACE_INCLUDE_DIRECTORIES "${d}/include")
  endif()
  if(NOT TARGET JPEG::JPEG)
    add_library(JPEG::JPEG STATIC IMPORTED GLOBAL)
    set_target_properties(JPEG::JPEG PROPERTIES IMPORTED_LOCATION "${d}/lib/libjpeg.a"
                          INTERFACE_INCLUDE_DIRECTORIES "${d}/include")
  endif()
  if(NOT TARGET PNG::PNG)
    add_library(PNG::PNG STATIC IMPORTED GLOBAL)
    set_target_properties(PNG::PNG PROPERTIES IMPORTED_LOCATION "${d}/lib/libpng16.a"
                          INTERFACE_INCLUDE_DIRECTORIES "${d}/include" INTERFACE_LINK_LIBRARIES "ZLIB::ZLIB;m")
  endif()
  if(NOT TARGET Eigen3::Eigen)
    add_library(Eigen3::Eigen INTERFACE IMPORTED GLOBAL)
    set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${d}/include/eigen3")
  endif()
  if(NOT TARGET GTest::gtest)
    add_library(GTest::gtest STATIC IMPORTED GLOBAL)
    set_target_properties(GTest::gtest PROPERTIES IMPORTED_LOCATION "${d}/lib/libgtest.a"
                          INTERFACE_INCLUDE_DIRECTORIES "${d}/include" INTERFACE_LINK_LIBRARIES Threads::Threads)
  endif()
endfunction()
