# commserver C++ client: a library (robot, environment and control clients over POSIX
# sockets), its tests and the step-loop example.  Depends on msgpack-cxx only.
cmake_minimum_required(VERSION 3.16)
project(commserver VERSION 0.1.0 LANGUAGES CXX)

option(COMMSERVER_BUILD_TESTS "Build the unit tests and the integration program" ${PROJECT_IS_TOP_LEVEL})
option(COMMSERVER_BUILD_EXAMPLES "Build clients/cpp/examples" ${PROJECT_IS_TOP_LEVEL})
option(COMMSERVER_STRICT "Warnings are errors (the suite's build)" OFF)
option(COMMSERVER_SANITIZE "AddressSanitizer and UBSan on every target" OFF)
if(COMMSERVER_STRICT)
  add_compile_options(-Werror)
endif()
if(COMMSERVER_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Debian's libmsgpack-cxx-dev names its package "msgpack" (target msgpackc-cxx); an
# upstream install names it "msgpack-cxx" (target msgpack-cxx).
find_package(msgpack-cxx CONFIG QUIET)
if(msgpack-cxx_FOUND)
  set(COMMSERVER_MSGPACK msgpack-cxx)
else()
  find_package(msgpack CONFIG REQUIRED)
  set(COMMSERVER_MSGPACK msgpackc-cxx)
endif()

add_library(commserver src/wire.cpp src/client.cpp)
add_library(commserver::commserver ALIAS commserver)
target_compile_features(commserver PUBLIC cxx_std_17)
target_compile_definitions(commserver PUBLIC MSGPACK_NO_BOOST)
target_include_directories(commserver PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(commserver PUBLIC ${COMMSERVER_MSGPACK})
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(commserver PRIVATE -Wall -Wextra -Wpedantic)
endif()
function(commserver_program name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE commserver::commserver)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${name} PRIVATE -Wall -Wextra)
  endif()
endfunction()
set_target_properties(commserver PROPERTIES POSITION_INDEPENDENT_CODE ON)

install(TARGETS commserver EXPORT commserverTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/commserver DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT commserverTargets NAMESPACE commserver::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/commserver)
configure_package_config_file(cmake/commserverConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/commserverConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/commserver)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/commserverConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/commserverConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/commserverConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/commserver)

if(COMMSERVER_BUILD_TESTS)
  enable_testing()
  commserver_program(test_wire tests/test_wire.cpp)
  add_test(NAME wire COMMAND test_wire ${CMAKE_CURRENT_SOURCE_DIR}/../../protocol/golden)
  # Needs a live server: tests/cpp/test_cpp.py runs it with the server's ports.
  commserver_program(integration tests/integration.cpp)
endif()

if(COMMSERVER_BUILD_EXAMPLES)
  commserver_program(step_loop examples/step_loop.cpp)
  commserver_program(round_trip examples/round_trip.cpp)
endif()
