find_package(glfw3 REQUIRED)
find_package(OpenGL REQUIRED)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
magloc_module(viewer DEPS magloc_bus glfw OpenGL::GL PkgConfig::IMGUI)
