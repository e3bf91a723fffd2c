# pytest suites of the Python module, run by ctest against the in-tree build (PYTHONPATH =
# build/python). Suites that compare with magpylib run in a venv made once in the build tree
# (tools/test_venv.py: Debian's numpy/scipy/pytest plus magpylib from PyPI); the others run on
# the interpreter the module was built for. One more test (label pip) really runs
# `python3 -m pip install .` into a venv and imports the result.
set(MAGLOC_PY_TESTS ${CMAKE_CURRENT_SOURCE_DIR})
set(MAGLOC_PY_VENV ${CMAKE_BINARY_DIR}/python-test-venv)
set(MAGLOC_PY_ENV "PYTHONPATH=${CMAKE_BINARY_DIR}/python" "MAGLOC_BIN=$<TARGET_FILE:magloc>"
  "PYTHONDONTWRITEBYTECODE=1")
set(MAGLOC_PYTEST -m pytest -q -p no:cacheprovider -o console_output_style=classic)

add_test(NAME python_test_venv
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/../tools/test_venv.py
    --venv ${MAGLOC_PY_VENV} --requirements ${MAGLOC_PY_TESTS}/requirements.txt)
set_tests_properties(python_test_venv PROPERTIES FIXTURES_SETUP magloc_python_venv
  LABELS python TIMEOUT 600)

foreach(suite api bad_input recording sim)
  add_test(NAME python_${suite}
    COMMAND ${Python3_EXECUTABLE} ${MAGLOC_PYTEST} ${MAGLOC_PY_TESTS}/test_${suite}.py)
  set_tests_properties(python_${suite} PROPERTIES ENVIRONMENT "${MAGLOC_PY_ENV}"
    LABELS python TIMEOUT 120)
endforeach()
# The suites on the numpy users get from PyPI (2.x) in a plain venv, beside Debian's 1.24 above.
set(MAGLOC_PY_VENV_PLAIN ${CMAKE_BINARY_DIR}/python-test-venv-plain)
add_test(NAME python_test_venv_plain
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/../tools/test_venv.py --plain
    --venv ${MAGLOC_PY_VENV_PLAIN} --requirements ${MAGLOC_PY_TESTS}/requirements-plain.txt)
set_tests_properties(python_test_venv_plain PROPERTIES FIXTURES_SETUP magloc_python_venv_plain
  LABELS python TIMEOUT 600)
foreach(suite api bad_input recording sim)
  add_test(NAME python_${suite}_numpy2
    COMMAND ${MAGLOC_PY_VENV_PLAIN}/bin/python ${MAGLOC_PYTEST} ${MAGLOC_PY_TESTS}/test_${suite}.py)
  set_tests_properties(python_${suite}_numpy2 PROPERTIES ENVIRONMENT "${MAGLOC_PY_ENV}"
    FIXTURES_REQUIRED magloc_python_venv_plain LABELS python TIMEOUT 180)
endforeach()
foreach(suite fields_magpylib localize_magpylib)
  add_test(NAME python_${suite}
    COMMAND ${MAGLOC_PY_VENV}/bin/python ${MAGLOC_PYTEST} ${MAGLOC_PY_TESTS}/test_${suite}.py)
  set_tests_properties(python_${suite} PROPERTIES ENVIRONMENT "${MAGLOC_PY_ENV}"
    FIXTURES_REQUIRED magloc_python_venv LABELS "python;magpylib" TIMEOUT 180)
endforeach()

# python3 -m magloc.bench on a few frames: the benchmark runs, finds the C++ figure and the
# scipy reference (the 10,000-frame numbers are in the README).
add_test(NAME python_bench_smoke
  COMMAND ${Python3_EXECUTABLE} -m magloc.bench --frames 300 --scipy-frames 30 --repeats 1
    --cpp-seconds 0.01 --json)
set_tests_properties(python_bench_smoke PROPERTIES ENVIRONMENT "${MAGLOC_PY_ENV}"
  LABELS "python;bench" TIMEOUT 120
  PASS_REGULAR_EXPRESSION "\"dipole_python_over_cpp\".*\"dipole_python_over_scipy\"")

add_test(NAME python_pip_install
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/../tools/pip_install_check.py
    --source ${MAGLOC_SOURCE_DIR} --venv ${CMAKE_BINARY_DIR}/python-pip-venv
    --build-dir ${CMAKE_BINARY_DIR}-pip --cxx ${CMAKE_CXX_COMPILER} --cc ${CMAKE_C_COMPILER})
set_tests_properties(python_pip_install PROPERTIES LABELS "python;pip" TIMEOUT 1500
  RUN_SERIAL TRUE)
