# Sable: an Eulerian solver for dense granular material with unilateral
# incompressibility, on deal.II.
cmake_minimum_required(VERSION 3.13.4)

find_package(deal.II 9.4.0 REQUIRED HINTS ${DEAL_II_DIR} $ENV{DEAL_II_DIR})
foreach(_feature MPI P4EST TRILINOS HDF5 MUPARSER)
  if(NOT DEAL_II_WITH_${_feature})
    message(FATAL_ERROR "Sable needs deal.II configured with ${_feature}.")
  endif()
endforeach()

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Debug or Release" FORCE)
endif()
deal_ii_initialize_cached_variables()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

project(sable CXX)

# Ipopt: take the include path and the defines from pkg-config, but link only
# libipopt (see doc/theory.md, "Ipopt and MUMPS").
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED ipopt)
find_library(IPOPT_LIBRARY NAMES ipopt HINTS ${IPOPT_LIBRARY_DIRS} REQUIRED)

set(SABLE_SOURCES
  source/core/parameters.cc
  source/core/statistics.cc
  source/core/linear_algebra.cc
  source/mesh/geometry.cc
  source/mesh/box.cc
  source/mesh/drum.cc
  source/mesh/silo.cc
  source/mesh/gmsh.cc
  source/mesh/finite_volume_geometry.cc
  source/mesh/refinement.cc
  source/rheology/friction_models.cc
  source/drag/drag_laws.cc
  source/granular/initial_condition.cc
  source/granular/strain_rate_operator.cc
  source/granular/friction_solver.cc
  source/granular/granular_solver.cc
  source/solid_pressure/qp.cc
  source/solid_pressure/solver.cc
  source/solid_pressure/ipopt.cc
  source/solid_pressure/active_set.cc
  source/turbulence/wall_law.cc
  source/turbulence/turbulence_models.cc
  source/turbulence/k_epsilon.cc
  source/fluid/fluid_solver.cc
  source/coupling/interphase.cc
  source/io/output.cc
  source/io/postprocessors.cc
  source/io/flow_postprocessors.cc
  source/simulator/simulator.cc
  source/simulator/checkpoint.cc
  )

# A shared library, so that the self-registering plugins are never dropped.
add_library(sable SHARED ${SABLE_SOURCES})
target_include_directories(sable PUBLIC ${CMAKE_SOURCE_DIR}/include)
target_include_directories(sable SYSTEM PRIVATE ${IPOPT_INCLUDE_DIRS})
target_compile_options(sable PRIVATE ${IPOPT_CFLAGS_OTHER})
target_link_libraries(sable ${IPOPT_LIBRARY})
deal_ii_setup_target(sable)

add_executable(sable-bin source/main.cc)
set_target_properties(sable-bin PROPERTIES OUTPUT_NAME sable)
target_link_libraries(sable-bin sable)
deal_ii_setup_target(sable-bin)

add_executable(sable-benchmark contrib/benchmark/qp_benchmark.cc)
target_link_libraries(sable-benchmark sable)
deal_ii_setup_target(sable-benchmark)

enable_testing()
add_subdirectory(tests)
