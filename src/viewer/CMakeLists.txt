find_package(glfw3 REQUIRED)
find_package(OpenGL REQUIRED)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET GLOBAL stb)
magloc_module(viewer DEPS magloc_bus magloc_core magloc_lcmtypes glfw OpenGL::GL PkgConfig::IMGUI
  PkgConfig::STB Threads::Threads)
