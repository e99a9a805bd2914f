# A consumer project of the installed fop package (scripts/install-c.sh):
#   cmake -S examples/c -B build-c -DCMAKE_PREFIX_PATH=PREFIX -DFOP_PROBLEMS=examples/problems
#   cmake --build build-c && ctest --test-dir build-c
cmake_minimum_required(VERSION 3.16)
project(fop_c_examples LANGUAGES C)

find_package(fop 0.1 CONFIG REQUIRED)

add_executable(one_grasp one_grasp.c)
target_link_libraries(one_grasp PRIVATE fop::fop)
target_compile_options(one_grasp PRIVATE -Wall -Wextra -Werror -pedantic)
set_target_properties(one_grasp PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)

# The same program linked against the static library.
add_executable(one_grasp_static one_grasp.c)
target_link_libraries(one_grasp_static PRIVATE fop::fop_static)
set_target_properties(one_grasp_static PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)

set(FOP_PROBLEMS "" CACHE PATH "The examples/problems folder of the fop repository (for ctest)")
enable_testing()
if(FOP_PROBLEMS)
  foreach(p two-finger-gripper three-finger-hand soft-contact-grasp infeasible wrench-box)
    add_test(NAME one_grasp_${p} COMMAND one_grasp ${FOP_PROBLEMS}/${p}.json)
  endforeach()
  set_tests_properties(one_grasp_infeasible PROPERTIES PASS_REGULAR_EXPRESSION "infeasible: no contact forces")
  set_tests_properties(one_grasp_two-finger-gripper PROPERTIES PASS_REGULAR_EXPRESSION "status optimal")
  # The growing load is solved warm, every step, as the example says.
  set_tests_properties(one_grasp_three-finger-hand PROPERTIES
    PASS_REGULAR_EXPRESSION "load x1.10: optimal.*warm yes" FAIL_REGULAR_EXPRESSION "warm no")
  add_test(NAME one_grasp_static COMMAND one_grasp_static ${FOP_PROBLEMS}/three-finger-hand.json)
  add_test(NAME one_grasp_missing_file COMMAND one_grasp ${FOP_PROBLEMS}/no-such-file.json)
  set_tests_properties(one_grasp_missing_file PROPERTIES WILL_FAIL TRUE)
  find_program(VALGRIND valgrind)
  if(VALGRIND)
    foreach(p three-finger-hand infeasible)
      add_test(NAME one_grasp_memcheck_${p}
        COMMAND ${VALGRIND} --tool=memcheck --error-exitcode=99 --leak-check=full
                --show-leak-kinds=definite,indirect,possible
                --errors-for-leak-kinds=definite,indirect,possible
                $<TARGET_FILE:one_grasp> ${FOP_PROBLEMS}/${p}.json)
    endforeach()
  endif()
endif()
