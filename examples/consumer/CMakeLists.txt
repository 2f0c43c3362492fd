# A project that uses an installed Smart Taxi: the core library only (no SQLite, TOML, JSON or
# gnuplot come with it). Configure against an install prefix:
#   cmake --install build --prefix /tmp/smarttaxi
#   cmake -S examples/consumer -B /tmp/consumer -DCMAKE_PREFIX_PATH=/tmp/smarttaxi
#   cmake --build /tmp/consumer && /tmp/consumer/consumer
# tests/layering/consume_installed.py does that in a ctest.
cmake_minimum_required(VERSION 3.25)
project(smarttaxi_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(smarttaxi 0.1 REQUIRED COMPONENTS core)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE smarttaxi::core)
