# A consumer project of the installed fop package (scripts/install-c.sh):
#   cmake -S examples/cpp -B build-cpp -DCMAKE_PREFIX_PATH=PREFIX \
#         -DFOP_PROBLEMS=examples/problems -DFOPD_SERVICE=NAME   # NAME: a running fopd
#   cmake --build build-cpp && ctest --test-dir build-cpp
cmake_minimum_required(VERSION 3.16)
project(fop_cpp_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(fop 0.1 CONFIG REQUIRED)
find_package(Threads REQUIRED)

add_executable(hand_closure hand_closure.cpp)
target_link_libraries(hand_closure PRIVATE fop::fop)
add_executable(controller controller.cpp)
target_link_libraries(controller PRIVATE fop::fop Threads::Threads)
foreach(t hand_closure controller)
  target_compile_options(${t} PRIVATE -Wall -Wextra -Werror -pedantic)
endforeach()

set(FOP_PROBLEMS "" CACHE PATH "The examples/problems folder of the fop repository (for ctest)")
set(FOPD_SERVICE "" CACHE STRING "Service name of a running fopd (for the controller test)")
enable_testing()
if(FOP_PROBLEMS)
  add_test(NAME hand_closure COMMAND hand_closure ${FOP_PROBLEMS}/closure.jsonl)
  set_tests_properties(hand_closure PROPERTIES
    PASS_REGULAR_EXPRESSION "three-finger-hand-closure: force closure.*two-finger-gripper-closure: not force closure")
endif()
if(FOPD_SERVICE)
  add_test(NAME controller COMMAND controller --service ${FOPD_SERVICE} --seconds 2)
endif()
