# The `magloc` Python package: the extension module _magloc (python/src, pybind11) linked with
# the same static libraries as the magloc binary, plus the pure re-export layer (python/magloc).
# In the build tree it lands in build/python/magloc, so PYTHONPATH=build/python imports it;
# `pip install .` (scikit-build-core, pyproject.toml) installs the same targets into a wheel.
file(GLOB MAGLOC_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(_magloc MODULE NO_EXTRAS ${MAGLOC_PY_SOURCES})
target_link_libraries(_magloc PRIVATE magloc_core magloc_physics magloc_sensors magloc_localize
  magloc_bus magloc_calib magloc_sim magloc_lcmtypes magloc_warnings)
set(MAGLOC_PY_OUT ${CMAKE_BINARY_DIR}/python/magloc)
set_target_properties(_magloc PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON LIBRARY_OUTPUT_DIRECTORY ${MAGLOC_PY_OUT})

# The package's .py/.pyi files next to the module (copied again when one changes).
file(GLOB MAGLOC_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/magloc/*.py
  ${CMAKE_CURRENT_SOURCE_DIR}/magloc/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/magloc/py.typed)
set(MAGLOC_PY_COPIES)
foreach(f ${MAGLOC_PY_FILES})
  get_filename_component(n ${f} NAME)
  add_custom_command(OUTPUT ${MAGLOC_PY_OUT}/${n}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${MAGLOC_PY_OUT}/${n}
    DEPENDS ${f} VERBATIM)
  list(APPEND MAGLOC_PY_COPIES ${MAGLOC_PY_OUT}/${n})
endforeach()
add_custom_target(magloc_python_files DEPENDS ${MAGLOC_PY_COPIES})
add_dependencies(_magloc magloc_python_files)

if(SKBUILD)
  # The wheel: the module and the models it loads by default (rigs, coil table). The .py files
  # come from wheel.packages in pyproject.toml.
  install(TARGETS _magloc LIBRARY DESTINATION magloc COMPONENT python)
  install(DIRECTORY ${MAGLOC_MODELS_DIR}/ DESTINATION magloc/models COMPONENT python)
endif()

if(MAGLOC_BUILD_TESTS)
  add_subdirectory(tests)
endif()
