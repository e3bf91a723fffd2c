# Host tools.
# gen_coil_table: writes models/coil_table.txt from the exact thick-coil evaluator.
add_executable(gen_coil_table gen_coil_table.cpp)
target_link_libraries(gen_coil_table PRIVATE magloc_physics magloc_core CLI11::CLI11 magloc_warnings)
# `cmake --build <dir> --target coil_table` regenerates the shipped table (byte-identical).
add_custom_target(coil_table
  COMMAND gen_coil_table --out ${MAGLOC_MODELS_DIR}/coil_table.txt
  DEPENDS gen_coil_table
  COMMENT "Regenerating models/coil_table.txt"
  VERBATIM)
