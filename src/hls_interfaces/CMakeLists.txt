cmake_minimum_required(VERSION 3.20)
project(hls_interfaces)

# --- Which ROS, and which Python -------------------------------------------------------------
# On a Jazzy machine ROS is /opt/ros/jazzy (sourced: AMENT_PREFIX_PATH) and its Python the
# system one. Here ROS comes as PyPI wheels in a virtual environment, and that environment is
# the ament prefix: share/ament_cmake, lib/*.so and bin/python3 side by side. The generated
# Python extension must be built for the Python that has rclpy, so when the prefix that holds
# ament_cmake is such a venv its bin/python3 is the one used (ament would otherwise take the
# first python3 on PATH). The prefix is looked for on AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH and
# next to PATH's bin/ entries (where CMake's find_package looks too).
set(_hls_candidates $ENV{AMENT_PREFIX_PATH} $ENV{CMAKE_PREFIX_PATH} ${CMAKE_PREFIX_PATH})
string(REPLACE ":" ";" _hls_candidates "${_hls_candidates}")
set(_hls_path "$ENV{PATH}")
string(REPLACE ":" ";" _hls_path "${_hls_path}")
foreach(_dir IN LISTS _hls_path)
  if(_dir MATCHES "/bin/?$")
    get_filename_component(_parent "${_dir}" DIRECTORY)
    list(APPEND _hls_candidates "${_parent}")
  endif()
endforeach()
set(HLS_ROS_PREFIX "")
foreach(_prefix IN LISTS _hls_candidates)
  if(_prefix AND EXISTS "${_prefix}/share/ament_cmake/cmake/ament_cmakeConfig.cmake")
    set(HLS_ROS_PREFIX "${_prefix}")
    break()
  endif()
endforeach()
if(NOT HLS_ROS_PREFIX)
  message(FATAL_ERROR
    "hls_interfaces: ament_cmake not found on AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH or PATH. "
    "Point AMENT_PREFIX_PATH at the project venv (export AMENT_PREFIX_PATH=<repo>/.venv, "
    "after `make venv`) or source /opt/ros/jazzy/setup.bash.")
endif()
list(APPEND CMAKE_PREFIX_PATH "${HLS_ROS_PREFIX}")
# rosidl finds its generators and type supports through the ament index on AMENT_PREFIX_PATH.
if("$ENV{AMENT_PREFIX_PATH}" STREQUAL "")
  set(ENV{AMENT_PREFIX_PATH} "${HLS_ROS_PREFIX}")
endif()
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS "${HLS_ROS_PREFIX}/bin/python3"
   AND EXISTS "${HLS_ROS_PREFIX}/pyvenv.cfg")
  set(Python3_EXECUTABLE "${HLS_ROS_PREFIX}/bin/python3")
endif()
message(STATUS "hls_interfaces: ROS prefix ${HLS_ROS_PREFIX}, Python ${Python3_EXECUTABLE}")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rcl_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
# rosidl_generate_interfaces finds action_msgs itself for an action, after the include-path
# fix below; found here, its targets (and service_msgs') are fixed with the others.
find_package(action_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

# --- The PyPI wheels' /opt/python include paths ----------------------------------------------
# The message wheels were built in a manylinux container: the imported targets
# <pkg>::<pkg>__rosidl_generator_py carry INTERFACE_INCLUDE_DIRECTORIES of that machine's
# Python (/opt/python/cp311-cp311/include/python3.11 and its numpy's include directory).
# CMake refuses to generate with an imported target that names a missing directory, so each
# missing Python or NumPy include directory is replaced by this build's own (same Python
# minor version, found above). The installed files are left as they are; any other missing
# directory is an error that names the target.
get_directory_property(_hls_imported IMPORTED_TARGETS)
foreach(_target IN LISTS _hls_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed "")
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
      list(APPEND _fixed "${_dir}")
    elseif(_dir MATCHES "/numpy/(_core/|core/)?include$")
      list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
      set(_changed TRUE)
    elseif(_dir MATCHES "/include/python3\\.[0-9]+$")
      list(APPEND _fixed ${Python3_INCLUDE_DIRS})
      set(_changed TRUE)
    else()
      message(FATAL_ERROR "hls_interfaces: imported target ${_target} names the include "
                          "directory ${_dir}, which does not exist")
    endif()
  endforeach()
  if(_changed)
    list(REMOVE_DUPLICATES _fixed)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    message(STATUS "hls_interfaces: ${_target}: build-machine include paths replaced by ${_fixed}")
  endif()
endforeach()

# --- Run-time library lookup -----------------------------------------------------------------
# The generated libraries would have no RPATH, and load only through LD_LIBRARY_PATH: the ROS
# wheels' bootstrapper (site-packages/ros_wheels_bootstrapper.pth) re-executes every venv
# Python with <venv>/lib on it, and a colcon install's setup.bash adds <install>/lib. The
# installed files also find their own libraries relative to themselves (lib/ for the
# libraries, lib/pythonX.Y/site-packages/hls_interfaces/ for the Python extensions) and their
# dependencies' libraries (the venv's lib/) by absolute path. DT_RPATH rather than RUNPATH:
# it is searched before LD_LIBRARY_PATH (the bootstrapper puts its directories in no fixed
# order), so a colcon install's extension loads its own libraries even when the venv holds
# an hls_interfaces too, and it also serves the dependencies' libraries, which have none.
# (rosidl's type-support dispatch still opens lib<pkg>__rosidl_typesupport_<impl>.so by a
# search of LD_LIBRARY_PATH: that part needs the environment above.)
set(CMAKE_INSTALL_RPATH "$ORIGIN;$ORIGIN/../../..")
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH TRUE)
add_link_options("LINKER:--disable-new-dtags")

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/StateSpace.msg"
  "msg/CurrentCommand.msg"
  "msg/ControllerState.msg"
  "msg/PlantState.msg"
  "msg/DesignRecord.msg"
  "msg/ControllerRecord.msg"
  "msg/LoopSamples.msg"
  "msg/DriveState.msg"
  "msg/ObservationBatch.msg"
  "action/MoveTo.action"
  DEPENDENCIES builtin_interfaces rcl_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
