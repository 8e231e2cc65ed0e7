# An external project built against an installed ds402 (.ci/install-check.sh):
# find_package(ds402 CONFIG) and the exported, namespaced targets.
cmake_minimum_required(VERSION 3.25)
project(ds402_consumer LANGUAGES CXX)

find_package(ds402 0.2 CONFIG REQUIRED)

add_executable(consumer ../consumer.cpp)
target_link_libraries(consumer PRIVATE ds402::master ds402::kinematics)
target_compile_features(consumer PRIVATE cxx_std_20)
