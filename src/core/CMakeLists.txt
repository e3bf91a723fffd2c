magloc_module(core DEPS Eigen3::Eigen yaml-cpp)
# Only rig.cpp needs the models folder; keeping the absolute path out of every other object's
# command line lets ccache share objects between clones of the tree.
set_source_files_properties(rig.cpp PROPERTIES COMPILE_DEFINITIONS
  "MAGLOC_MODELS_DIR=\"${MAGLOC_MODELS_DIR}\"")
