# A project outside the tree that uses the installed package.
cmake_minimum_required(VERSION 3.25)
project(warpcubes_consumer LANGUAGES CXX)
find_package(warpcubes REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE warpcubes::warpcubes)
