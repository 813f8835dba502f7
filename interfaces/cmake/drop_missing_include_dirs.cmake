# Included after project() (CMAKE_PROJECT_INCLUDE, set by interfaces/build.py).
#
# The PyPI ROS wheels export CMake targets (e.g. builtin_interfaces__rosidl_generator_py)
# whose INTERFACE_INCLUDE_DIRECTORIES name folders of the machine that built the wheels
# (/opt/python/cp311-cp311/include/python3.11), which CMake refuses at generate time as
# non-existent. At the end of the configure step, drop every such folder from every imported
# target; the wheels' files themselves are left alone.

function(_bubble_drop_missing_include_dirs)
  get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_kept "")
    set(_dropped "")
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      else()
        list(APPEND _dropped "${_dir}")
      endif()
    endforeach()
    if(_dropped)
      message(STATUS "Dropped from ${_target}: missing include folder(s) ${_dropped}")
      set_property(TARGET ${_target} PROPERTY INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _bubble_drop_missing_include_dirs)
