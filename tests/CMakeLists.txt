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

# The parameter reference in doc/ is generated from the code; it must match.
add_test(NAME doc.parameter_reference
  COMMAND bash ${CMAKE_SOURCE_DIR}/contrib/parameter_doc.sh
          $<TARGET_FILE:sable-bin> --check)
set_tests_properties(doc.parameter_reference PROPERTIES LABELS fast)
