# Hardens the C++ decoders lcm-gen 1.3.1 writes: a string field's length L (int32 from the wire,
# counting the terminating NUL) is checked only against the bytes left, so L <= 0 reaches
# `assign(p, L - 1)` (L = INT_MIN: signed overflow, undefined; L = 0: a length_error) and
# `pos += L` (moves backwards). Found by tests/fuzz/lcm_log_fuzzer under UBSan. Every such
# check becomes `L <= 0 || L > maxlen - pos`, so a bad length is a decode failure (-1), which
# the log reader counts as a corrupt event. Run by lcm/CMakeLists.txt after lcm-gen:
#   cmake -DDIR=<folder of the generated .hpp> -P harden_generated.cmake
file(GLOB headers "${DIR}/*.hpp")
foreach(h IN LISTS headers)
  file(READ "${h}" text)
  string(REGEX REPLACE "if\\((__[A-Za-z0-9_]+_len__) > maxlen - pos\\) return -1;"
         "if(\\1 <= 0 || \\1 > maxlen - pos) return -1;" hardened "${text}")
  if(NOT hardened STREQUAL text)
    file(WRITE "${h}" "${hardened}")
  endif()
endforeach()
