# Sable's test suite: deal.II's pickup tests (name.prm or name.cc beside
# name[.mpirun=N].output), plus the bad-input checks. Every test carries a
# ctest LABELS property: 'fast' (CI) or 'validation' (long comparisons).
set(TEST_TARGET sable-bin)
set(TEST_LIBRARIES sable)
set(TEST_TIME_LIMIT 600)

# Label every test defined in the current directory.
macro(sable_label_tests _label)
  get_property(_tests DIRECTORY PROPERTY TESTS)
  foreach(_t ${_tests})
    set_tests_properties(${_t} PROPERTIES LABELS "${_label}")
  endforeach()
endmacro()

add_subdirectory(granular)
add_subdirectory(solid_pressure)
add_subdirectory(input)
add_subdirectory(friction)
add_subdirectory(checkpoint)
add_subdirectory(fluid)

# The parameter reference in doc/ is generated from the code; it must match.
add_test(NAME doc.parameter_reference
  COMMAND bash ${CMAKE_SOURCE_DIR}/contrib/parameter_doc.sh
          $<TARGET_FILE:sable-bin> --check)
set_tests_properties(doc.parameter_reference PROPERTIES LABELS fast)

# The dry-granular validation suite (long: not in CI). Each case runs its
# sweep at three resolutions and fails outside its band; the tables and plots
# go to doc/validation/.
foreach(_case inclined janssen collapse silo drum)
  add_test(NAME validation.${_case}
    COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/contrib/validate.py ${_case}
            --sable $<TARGET_FILE:sable-bin> --jobs 2
            --runs ${CMAKE_BINARY_DIR}/validation-runs)
  set_tests_properties(validation.${_case} PROPERTIES
    LABELS validation TIMEOUT 36000)
endforeach()

# The adaptive-refinement study (long: not in CI): writes
# doc/refinement-study.md and fails when adaptive refinement does not reach
# the finest uniform run's error with fewer cells.
foreach(_case packed-bed collapse)
  add_test(NAME validation.refinement_${_case}
    COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/contrib/refinement_study.py
            ${_case} --sable $<TARGET_FILE:sable-bin>
            --runs ${CMAKE_BINARY_DIR}/refinement-runs)
  set_tests_properties(validation.refinement_${_case} PROPERTIES
    LABELS validation TIMEOUT 36000)
endforeach()
