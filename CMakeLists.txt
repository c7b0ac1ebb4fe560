# dlcc._kernel: the compiled closed loop (cpp/), linked against Pinocchio's C++ library from
# the `libpinocchio` wheel that `pin` depends on, bound with nanobind. Built by
# scikit-build-core (pyproject.toml); needs only a C++17 compiler beside the registry packages.
cmake_minimum_required(VERSION 3.18...3.30)
project(dlcc_kernel LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

# libpinocchio from the wheel is a baseline (SSE2) build: compiling this module with AVX changes
# Eigen's alignment of Model/Data and crashes at the first call.
if(CMAKE_CXX_FLAGS MATCHES "-march=|-mavx|-mfma")
  message(FATAL_ERROR "build dlcc's kernel without -march/-mavx/-mfma (the Pinocchio wheel is "
                      "a baseline x86-64 build; mixing them crashes): CXXFLAGS='${CMAKE_CXX_FLAGS}'")
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# Pinocchio, Eigen and Boost live under site-packages/cmeel.prefix of the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE CMEEL_PREFIX_PATH ERROR_QUIET)
string(REPLACE ":" ";" CMEEL_PREFIX_PATH "${CMEEL_PREFIX_PATH}")
list(PREPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIX_PATH})
set(Boost_NO_WARN_NEW_VERSIONS ON)  # CMake's FindBoost predates the wheel's Boost
find_package(pinocchio 4.1 REQUIRED)

# NOMINSIZE: nanobind would build the module with -Os, which makes the loop 3x slower.
nanobind_add_module(_kernel NB_STATIC NOMINSIZE cpp/kernel.cpp)
target_link_libraries(_kernel PRIVATE pinocchio::pinocchio_default ${CMAKE_DL_LIBS})
# No fused multiply-add contraction: the loop must round like its Python twin (numpy does not
# fuse), also on targets where FMA is baseline (aarch64).
target_compile_options(_kernel PRIVATE -ffp-contract=off)
# dlcc's version as pyproject.toml writes it (scikit-build-core passes it; the metadata's one
# source): dlcc.dynamics.generated names its libraries by it without importlib.metadata's 15 ms.
# Empty where the build does not say (then the Python side reads the metadata).
if(NOT DEFINED SKBUILD_PROJECT_VERSION_FULL)
  set(SKBUILD_PROJECT_VERSION_FULL "")
endif()
target_compile_definitions(_kernel PRIVATE DLCC_VERSION="${SKBUILD_PROJECT_VERSION_FULL}")
# Installed as site-packages/dlcc/_kernel*.so; Pinocchio's libraries are in
# site-packages/cmeel.prefix/lib (importing pinocchio first loads them too).
set_target_properties(_kernel PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _kernel LIBRARY DESTINATION dlcc)

# dlcc._symbolic: the arm's RNEA and ABA as CasADi functions with the payload as an input
# (cpp/symbolic.cpp), from Pinocchio's templates on casadi::SX. CasADi's C++ headers, CMake
# package and library (libcasadi.so.<soversion>) come from the `casadi` wheel, installed as
# site-packages/casadi; the module finds the library there at run time by its RPATH.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import importlib.util; print(importlib.util.find_spec('casadi').submodule_search_locations[0])"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE CASADI_PACKAGE_DIR RESULT_VARIABLE CASADI_FOUND)
if(NOT CASADI_FOUND EQUAL 0)
  message(FATAL_ERROR "dlcc._symbolic needs the `casadi` wheel in the build environment")
endif()
find_package(casadi CONFIG REQUIRED PATHS "${CASADI_PACKAGE_DIR}/cmake" NO_DEFAULT_PATH)
nanobind_add_module(_symbolic NB_STATIC NOMINSIZE cpp/symbolic.cpp)
target_link_libraries(_symbolic PRIVATE pinocchio::pinocchio_default casadi::casadi)
# The module runs once per arm and builds expression graphs, not numbers (seed6r's in 50 ms):
# -O1 compiles it in 15 % less time than -O3.
target_compile_options(_symbolic PRIVATE -O1)
set_target_properties(_symbolic PROPERTIES
  INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib;$ORIGIN/../casadi")
install(TARGETS _symbolic LIBRARY DESTINATION dlcc)
