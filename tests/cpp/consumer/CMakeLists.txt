# A project that only knows the installed package: find_package(commserver) must work.
cmake_minimum_required(VERSION 3.16)
project(commserver_consumer LANGUAGES CXX)
find_package(commserver 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE commserver::commserver)
