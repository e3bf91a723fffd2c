# magloc_find_arduino_sam_core(<var> <start_dir>): sets <var> (a cache variable,
# ARDUINO_SAM_CORE by convention) to an Arduino SAM core directory, unless it is already set.
# Looks for `shared/arduino-sam` in <start_dir> and each of its parent directories (the
# project's checkout sits beside `shared/`), then for the newest Boards-Manager install
# (~/.arduino15/packages/arduino/hardware/sam/<version>). Leaves <var> empty when none is found.
#
# magloc_check_arduino_sam_core(<dir> <error_var>): <error_var> is empty when <dir> holds what
# the Due build needs, else the reason it does not.

function(magloc_check_arduino_sam_core dir error_var)
  set(need
    platform.txt
    boards.txt
    cores/arduino/Arduino.h
    cores/arduino/main.cpp
    libraries/SPI/src/SPI.cpp
    system/libsam/chip.h
    system/CMSIS/CMSIS/Include/core_cm3.h
    system/CMSIS/Device/ATMEL/sam.h
    variants/arduino_due_x/variant.cpp
    variants/arduino_due_x/linker_scripts/gcc/flash.ld
    variants/arduino_due_x/libsam_sam3x8e_gcc_rel.a)
  set(missing)
  foreach(f ${need})
    if(NOT EXISTS "${dir}/${f}")
      list(APPEND missing ${f})
    endif()
  endforeach()
  if(missing)
    string(REPLACE ";" ", " missing "${missing}")
    set(${error_var} "${dir} is not an Arduino SAM core (missing: ${missing})" PARENT_SCOPE)
  else()
    set(${error_var} "" PARENT_SCOPE)
  endif()
endfunction()

function(magloc_find_arduino_sam_core var start_dir)
  if(${var})
    return()
  endif()
  set(found "")
  get_filename_component(dir "${start_dir}" ABSOLUTE)
  while(TRUE)
    if(EXISTS "${dir}/shared/arduino-sam/cores/arduino/Arduino.h")
      set(found "${dir}/shared/arduino-sam")
      break()
    endif()
    get_filename_component(parent "${dir}" DIRECTORY)
    if(parent STREQUAL dir)
      break()
    endif()
    set(dir "${parent}")
  endwhile()
  if(NOT found AND DEFINED ENV{HOME})
    file(GLOB installs LIST_DIRECTORIES true "$ENV{HOME}/.arduino15/packages/arduino/hardware/sam/*")
    if(installs)
      list(SORT installs COMPARE NATURAL ORDER DESCENDING)
      list(GET installs 0 found)
    endif()
  endif()
  set(${var} "${found}" CACHE PATH
    "Arduino SAM core (a Boards-Manager install ~/.arduino15/packages/arduino/hardware/sam/<v>, or ../shared/arduino-sam)"
    FORCE)
endfunction()
