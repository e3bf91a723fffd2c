#include "magloc/viewer/renderer.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>

#include <imgui.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>

#include "magloc/core/units.h"

namespace magloc::viewer {

namespace {

std::string g_glfw_error;  // last GLFW error text (GLFW reports errors through a callback)

void OnGlfwError(int code, const char* text) {
  g_glfw_error = std::to_string(code) + ": " + (text != nullptr ? text : "");
}

ImU32 ToU32(const Rgba& c, float alpha_scale = 1.0f) {
  return ImGui::ColorConvertFloat4ToU32(ImVec4(c.r, c.g, c.b, c.a * alpha_scale));
}
ImVec2 V(const Eigen::Vector2d& p) { return ImVec2(static_cast<float>(p.x()), static_cast<float>(p.y())); }
ImVec2 V(double x, double y) { return ImVec2(static_cast<float>(x), static_cast<float>(y)); }

const ImU32 kBackground = IM_COL32(236, 236, 232, 255);
const ImU32 kPanelFill = IM_COL32(255, 255, 255, 255);
const ImU32 kPanelBorder = IM_COL32(120, 120, 120, 255);
const ImU32 kGridMinor = IM_COL32(232, 232, 232, 255);
const ImU32 kGridZero = IM_COL32(180, 180, 180, 255);
const ImU32 kText = IM_COL32(30, 30, 30, 255);
const ImU32 kTextDim = IM_COL32(110, 110, 110, 255);
const ImU32 kSensorDot = IM_COL32(25, 70, 215, 255);
const ImU32 kFieldRed = IM_COL32(215, 25, 25, 255);
const ImU32 kFieldWeak = IM_COL32(70, 120, 235, 255);
const ImU32 kSaturated = IM_COL32(190, 150, 0, 255);  // dark gold ring
const ImU32 kWorkspace = IM_COL32(60, 160, 90, 150);

const char* const kKnownLocalizers[] = {"OPTOTRAK", "DIPOLE", "MAGLEV", "GIVEN_ORIENTATION"};

ImFont* g_font_bold = nullptr;

const char* StatusName(int status) {
  switch (status) {
    case 0: return "ok";
    case 1: return "not converged";
    case 2: return "implausible";
    case 3: return "no data";
    case 4: return "cold start";
  }
  return "?";
}

/// Dashed line from a to b.
void DashedLine(ImDrawList* dl, ImVec2 a, ImVec2 b, ImU32 col, float dash, float thickness) {
  const float dx = b.x - a.x, dy = b.y - a.y;
  const float len = std::sqrt(dx * dx + dy * dy);
  if (len < 1e-3f) return;
  for (float s = 0.0f; s < len; s += 2.0f * dash) {
    const float e = std::min(len, s + dash);
    dl->AddLine(ImVec2(a.x + dx * s / len, a.y + dy * s / len),
                ImVec2(a.x + dx * e / len, a.y + dy * e / len), col, thickness);
  }
}

void SwatchDot(ImU32 col, float radius, bool ring = false) {
  const ImVec2 p = ImGui::GetCursorScreenPos();
  const float h = ImGui::GetTextLineHeight();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImVec2 c(p.x + h * 0.5f, p.y + h * 0.5f);
  if (ring) {
    dl->AddCircle(c, radius, col, 20, 2.0f);
  } else {
    dl->AddCircleFilled(c, radius, col, 20);
    dl->AddCircle(c, radius, IM_COL32(255, 255, 255, 255), 20, 1.0f);
  }
  ImGui::Dummy(ImVec2(h, h));
  ImGui::SameLine();
}

void SwatchLine(ImU32 col, float length, float thickness, bool dot = true) {
  const ImVec2 p = ImGui::GetCursorScreenPos();
  const float h = ImGui::GetTextLineHeight();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImVec2 a(p.x + 4.0f, p.y + h * 0.5f);
  dl->AddLine(a, ImVec2(a.x + length, a.y), col, thickness);
  if (dot) dl->AddCircleFilled(a, 3.5f, kSensorDot, 12);
  ImGui::Dummy(ImVec2(length + 8.0f, h));
  ImGui::SameLine();
}

void SwatchSquare(ImU32 col) {
  const ImVec2 p = ImGui::GetCursorScreenPos();
  const float h = ImGui::GetTextLineHeight();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  dl->AddRectFilled(ImVec2(p.x + 1, p.y + 1), ImVec2(p.x + h - 1, p.y + h - 1), col);
  dl->AddRect(ImVec2(p.x + 1, p.y + 1), ImVec2(p.x + h - 1, p.y + h - 1), IM_COL32(90, 90, 90, 255));
  ImGui::Dummy(ImVec2(h, h));
  ImGui::SameLine();
}

double Percentile90(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t k = static_cast<std::size_t>(0.9 * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

// ------------------------------------------------------------------------------------ PNG --

}  // namespace magloc::viewer

#include <stb_image_write.h>

namespace magloc::viewer {

bool WritePng(const std::string& path, const Image& image, std::string* error) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != 4u * static_cast<std::size_t>(image.width) *
                                static_cast<std::size_t>(image.height)) {
    if (error != nullptr) *error = "empty or inconsistent image";
    return false;
  }
  if (stbi_write_png(path.c_str(), image.width, image.height, 4, image.rgba.data(),
                     4 * image.width) == 0) {
    if (error != nullptr) *error = "cannot write PNG '" + path + "'";
    return false;
  }
  return true;
}

// ------------------------------------------------------------------------- context set-up --

Renderer::Renderer(const Rig& rig, bool visible, int width, int height, const std::string& title)
    : rig_(rig), bounds_(BoundsOfRig(rig)) {
  const char* display = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if ((display == nullptr || *display == '\0') && (wayland == nullptr || *wayland == '\0')) {
    throw DisplayError(
        "no display (DISPLAY is not set): run under a virtual X server, e.g. "
        "`xvfb-run -a magloc viewer ...`");
  }
  glfwSetErrorCallback(OnGlfwError);
  if (glfwInit() != GLFW_TRUE) {
    throw DisplayError("cannot initialise GLFW (" + g_glfw_error +
                       "): is the display reachable? Headless: use `xvfb-run -a magloc viewer ...`");
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, visible ? GLFW_TRUE : GLFW_FALSE);
  glfwWindowHint(GLFW_SAMPLES, 0);  // ImGui anti-aliases its own shapes
  window_ = glfwCreateWindow(std::max(64, width), std::max(64, height), title.c_str(), nullptr,
                             nullptr);
  if (window_ == nullptr) {
    const std::string why = g_glfw_error;
    glfwTerminate();
    throw DisplayError("cannot create an OpenGL 3.3 core window (" + why + ")");
  }
  glfwMakeContextCurrent(window_);
  glfwSwapInterval(1);

  IMGUI_CHECKVERSION();
  imgui_ = ImGui::CreateContext();
  ImGui::SetCurrentContext(imgui_);
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = nullptr;
  io.LogFilename = nullptr;
  const char* regular = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
  const char* bold = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf";
  ImFont* font = nullptr;
  if (FILE* f = std::fopen(regular, "rb")) {
    std::fclose(f);
    font = io.Fonts->AddFontFromFileTTF(regular, 15.0f);
  }
  if (font == nullptr) io.Fonts->AddFontDefault();
  g_font_bold = nullptr;
  if (FILE* f = std::fopen(bold, "rb")) {
    std::fclose(f);
    g_font_bold = io.Fonts->AddFontFromFileTTF(bold, 15.0f);
  }
  ImGui::StyleColorsLight();
  ImGuiStyle& style = ImGui::GetStyle();
  style.WindowRounding = 4.0f;
  style.FrameRounding = 3.0f;
  style.WindowBorderSize = 1.0f;
  style.WindowPadding = ImVec2(10, 8);
  style.ItemSpacing = ImVec2(8, 3);
  style.CellPadding = ImVec2(6, 1);
  style.Colors[ImGuiCol_WindowBg] = ImVec4(1.0f, 1.0f, 1.0f, 0.94f);
  style.Colors[ImGuiCol_Border] = ImVec4(0.55f, 0.55f, 0.55f, 0.6f);
  if (visible) {
    ImGui_ImplGlfw_InitForOpenGL(window_, true);
    glfw_backend_ = true;
  }
  ImGui_ImplOpenGL3_Init("#version 330 core");
}

Renderer::~Renderer() {
  if (window_ != nullptr) glfwMakeContextCurrent(window_);
  if (fbo_ != 0) glDeleteFramebuffers(1, &fbo_);
  if (colour_rb_ != 0) glDeleteRenderbuffers(1, &colour_rb_);
  if (imgui_ != nullptr) {
    ImGui::SetCurrentContext(imgui_);
    ImGui_ImplOpenGL3_Shutdown();
    if (glfw_backend_) ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext(imgui_);
  }
  if (window_ != nullptr) glfwDestroyWindow(window_);
  glfwTerminate();
}

// ----------------------------------------------------------------------------- rendering --

Image Renderer::RenderOffscreen(const ViewerState& state, ViewSettings* settings,
                                const SessionInfo& session, int width, int height) {
  glfwMakeContextCurrent(window_);
  ImGui::SetCurrentContext(imgui_);
  width = std::max(64, width);
  height = std::max(64, height);
  if (fbo_ == 0 || fbo_width_ != width || fbo_height_ != height) {
    if (fbo_ == 0) glGenFramebuffers(1, &fbo_);
    if (colour_rb_ == 0) glGenRenderbuffers(1, &colour_rb_);
    glBindRenderbuffer(GL_RENDERBUFFER, colour_rb_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_rb_);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
      glBindFramebuffer(GL_FRAMEBUFFER, 0);
      throw DisplayError("off-screen framebuffer incomplete");
    }
    fbo_width_ = width;
    fbo_height_ = height;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, width, height);
  ImGuiIO& io = ImGui::GetIO();
  // Auto-sized ImGui windows take a frame to measure themselves: draw a few, keep the last.
  for (int pass = 0; pass < 3; ++pass) {
    ImGui_ImplOpenGL3_NewFrame();
    io.DisplaySize = ImVec2(static_cast<float>(width), static_cast<float>(height));
    io.DisplayFramebufferScale = ImVec2(1.0f, 1.0f);
    io.DeltaTime = 1.0f / 60.0f;
    io.MousePos = ImVec2(-FLT_MAX, -FLT_MAX);
    ImGui::NewFrame();
    BuildFrame(state, settings, session, width, height, false, nullptr);
    ImGui::Render();
  }
  const ImVec4 bg = ImGui::ColorConvertU32ToFloat4(kBackground);
  glClearColor(bg.x, bg.y, bg.z, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  glFinish();

  Image image;
  image.width = width;
  image.height = height;
  image.rgba.resize(4u * static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  std::vector<std::uint8_t> flipped(image.rgba.size());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, flipped.data());
  const std::size_t row = 4u * static_cast<std::size_t>(width);
  for (int y = 0; y < height; ++y) {
    std::copy_n(flipped.data() + row * static_cast<std::size_t>(height - 1 - y), row,
                image.rgba.data() + row * static_cast<std::size_t>(y));
  }
  for (std::size_t i = 3; i < image.rgba.size(); i += 4) image.rgba[i] = 255;
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  return image;
}

UiRequests Renderer::RenderToWindow(const ViewerState& state, ViewSettings* settings,
                                    const SessionInfo& session, Image* capture) {
  glfwMakeContextCurrent(window_);
  ImGui::SetCurrentContext(imgui_);
  UiRequests requests;
  ImGui_ImplOpenGL3_NewFrame();
  if (glfw_backend_) ImGui_ImplGlfw_NewFrame();
  ImGui::NewFrame();
  int fb_w = 0, fb_h = 0;
  glfwGetFramebufferSize(window_, &fb_w, &fb_h);
  const ImVec2 size = ImGui::GetIO().DisplaySize;
  BuildFrame(state, settings, session, size.x, size.y, true, &requests);
  ImGui::Render();
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glViewport(0, 0, fb_w, fb_h);
  const ImVec4 bg = ImGui::ColorConvertU32ToFloat4(kBackground);
  glClearColor(bg.x, bg.y, bg.z, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  if (capture != nullptr && fb_w > 0 && fb_h > 0) {
    capture->width = fb_w;
    capture->height = fb_h;
    std::vector<std::uint8_t> flipped(4u * static_cast<std::size_t>(fb_w) *
                                      static_cast<std::size_t>(fb_h));
    capture->rgba.resize(flipped.size());
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadBuffer(GL_BACK);
    glReadPixels(0, 0, fb_w, fb_h, GL_RGBA, GL_UNSIGNED_BYTE, flipped.data());
    const std::size_t row = 4u * static_cast<std::size_t>(fb_w);
    for (int y = 0; y < fb_h; ++y) {
      std::copy_n(flipped.data() + row * static_cast<std::size_t>(fb_h - 1 - y), row,
                  capture->rgba.data() + row * static_cast<std::size_t>(y));
    }
    for (std::size_t i = 3; i < capture->rgba.size(); i += 4) capture->rgba[i] = 255;
  }
  glfwSwapBuffers(window_);
  return requests;
}

// ------------------------------------------------------------------------------ the frame --

void Renderer::BuildFrame(const ViewerState& state, ViewSettings* settings,
                          const SessionInfo& session, double width, double height,
                          bool interactive, UiRequests* requests) {
  ViewSettings& s = *settings;
  LayoutOptions layout;
  // Panels start below the statistics and legend overlays (measured on the previous frame).
  layout.top_px = std::max(60.0, overlay_bottom_px_ + 34.0);
  overlay_bottom_px_ = 0.0;
  ImGuiIO& io = ImGui::GetIO();

  // --- Mouse: zoom about the cursor (wheel), pan (left drag), reset (double click).
  if (interactive) {
    panels_ = LayoutPanels(static_cast<int>(width), static_cast<int>(height), bounds_,
                           s.transforms, layout);
    const Eigen::Vector2d mouse(io.MousePos.x, io.MousePos.y);
    if (!io.WantCaptureMouse) {
      for (int i = 0; i < 3; ++i) {
        const Panel& p = panels_[static_cast<std::size_t>(i)];
        ViewTransform& t = s.transforms[static_cast<std::size_t>(i)];
        if (!p.rect.Contains(mouse)) continue;
        if (io.MouseWheel != 0.0f) {
          const Eigen::Vector2d world = p.ToPlaneMm(mouse);
          const double new_zoom = std::clamp(t.zoom * std::pow(1.15, io.MouseWheel), 0.2, 50.0);
          const double new_scale = p.px_per_mm / t.zoom * new_zoom;
          const Eigen::Vector2d off((mouse.x() - p.rect.x - 0.5 * p.rect.width) / new_scale,
                                    -(mouse.y() - p.rect.y - 0.5 * p.rect.height) / new_scale);
          const Eigen::Vector2d base = p.centre_mm - t.pan_mm;
          t.pan_mm = world - off - base;
          t.zoom = new_zoom;
        }
        if (ImGui::IsMouseDoubleClicked(0)) t = ViewTransform();
        if (ImGui::IsMouseClicked(0)) drag_panel_ = i;
      }
    }
    if (drag_panel_ >= 0 && ImGui::IsMouseDown(0)) {
      const Panel& p = panels_[static_cast<std::size_t>(drag_panel_)];
      ViewTransform& t = s.transforms[static_cast<std::size_t>(drag_panel_)];
      t.pan_mm += Eigen::Vector2d(-io.MouseDelta.x / p.px_per_mm, io.MouseDelta.y / p.px_per_mm);
    } else {
      drag_panel_ = -1;
    }
    if (!io.WantCaptureKeyboard && requests != nullptr) {
      if (ImGui::IsKeyPressed(GLFW_KEY_H, false)) s.layers.help = !s.layers.help;
      if (ImGui::IsKeyPressed(GLFW_KEY_SPACE, false)) requests->toggle_pause = true;
      if (ImGui::IsKeyPressed(GLFW_KEY_RIGHT) || ImGui::IsKeyPressed(GLFW_KEY_PERIOD))
        requests->step = true;
      if (ImGui::IsKeyPressed(GLFW_KEY_LEFT)) {
        requests->seek = true;
        requests->seek_to_s = session.replay_time_s - 1.0;
      }
      if (ImGui::IsKeyPressed(GLFW_KEY_HOME, false)) {
        requests->seek = true;
        requests->seek_to_s = 0.0;
      }
      if (ImGui::IsKeyPressed(GLFW_KEY_EQUAL) || ImGui::IsKeyPressed(GLFW_KEY_KP_ADD))
        requests->speed = std::min(64.0, session.replay_speed * 2.0);
      if (ImGui::IsKeyPressed(GLFW_KEY_MINUS) || ImGui::IsKeyPressed(GLFW_KEY_KP_SUBTRACT))
        requests->speed = std::max(1.0 / 64.0, session.replay_speed / 2.0);
      if (ImGui::IsKeyPressed(GLFW_KEY_P, false) || ImGui::IsKeyPressed(GLFW_KEY_F12, false))
        requests->screenshot = true;
      if (ImGui::IsKeyPressed(GLFW_KEY_R, false)) requests->reset_views = true;
      if (ImGui::IsKeyPressed(GLFW_KEY_Q, false) || ImGui::IsKeyPressed(GLFW_KEY_ESCAPE, false))
        requests->quit = true;
      if (ImGui::IsKeyPressed(GLFW_KEY_C, false)) s.layers.controls = !s.layers.controls;
      if (ImGui::IsKeyPressed(GLFW_KEY_L, false)) s.layers.legend = !s.layers.legend;
      if (ImGui::IsKeyPressed(GLFW_KEY_T, false)) s.layers.stats = !s.layers.stats;
      bool* toggles[] = {&s.layers.sensors, &s.layers.field,     &s.layers.coils,
                         &s.layers.estimates, &s.layers.truth, &s.layers.grid,
                         &s.layers.workspace};
      for (int k = 0; k < 7; ++k) {
        if (ImGui::IsKeyPressed(GLFW_KEY_1 + k, false)) *toggles[k] = !*toggles[k];
      }
    }
    if (requests != nullptr && requests->reset_views) {
      for (ViewTransform& t : s.transforms) t = ViewTransform();
    }
  }
  panels_ = LayoutPanels(static_cast<int>(width), static_cast<int>(height), bounds_,
                         s.transforms, layout);

  // --- Field-line scale.
  const std::size_t num_sensors = rig_.sensors.size();
  std::vector<Eigen::Vector3d> field_gauss(num_sensors, Eigen::Vector3d::Zero());
  std::vector<bool> saturated(num_sensors, false);
  std::vector<double> magnitudes;
  bool have_field = state.frame.have;
  if (have_field) {
    for (std::size_t i = 0; i < num_sensors; ++i) {
      for (int a = 0; a < 3; ++a) {
        const std::size_t k = 3 * i + static_cast<std::size_t>(a);
        if (k >= state.frame.field_T.size()) {
          saturated[i] = true;
          continue;
        }
        if (!state.frame.valid[k]) saturated[i] = true;
        else field_gauss[i][a] = state.frame.field_T[k] * kGaussPerTesla;
      }
      magnitudes.push_back(field_gauss[i].norm());
    }
    if (s.auto_field_gain) {
      const double p90 = Percentile90(magnitudes);
      if (p90 > 1e-9) {
        const double target = 0.8 * s.field_max_mm / p90;
        s.field_gain_mm_per_gauss =
            interactive ? 0.85 * s.field_gain_mm_per_gauss + 0.15 * target : target;
      }
    }
  }

  // --- The three panels.
  ImDrawList* dl = ImGui::GetBackgroundDrawList();
  const double limit_default = rig_.coils.empty() ? 4.0 : rig_.coils.front().current_limit_A;
  for (const Panel& p : panels_) {
    const ImVec2 r0 = V(p.rect.x, p.rect.y);
    const ImVec2 r1 = V(p.rect.x + p.rect.width, p.rect.y + p.rect.height);
    dl->AddRectFilled(r0, r1, kPanelFill);
    // Title and axis names.
    {
      const char* title = ViewTitle(p.view);
      if (g_font_bold != nullptr) ImGui::PushFont(g_font_bold);
      ImFont* font = ImGui::GetFont();
      const float fs = ImGui::GetFontSize() * 1.1f;
      const ImVec2 ts = font->CalcTextSizeA(fs, FLT_MAX, 0.0f, title);
      dl->AddText(font, fs, V(p.rect.x + 0.5 * p.rect.width - 0.5 * ts.x, p.rect.y - ts.y - 6.0),
                  kText, title);
      if (g_font_bold != nullptr) ImGui::PopFont();
    }
    const Eigen::Vector2d lo = p.ToPlaneMm(Eigen::Vector2d(p.rect.x, p.rect.y + p.rect.height));
    const Eigen::Vector2d hi = p.ToPlaneMm(Eigen::Vector2d(p.rect.x + p.rect.width, p.rect.y));
    const double step = NiceTickStep_mm(p.px_per_mm, 42.0);
    char buf[64];
    // Horizontal axis ticks (below the panel) and vertical grid lines.
    for (const double v : TickValues(lo.x(), hi.x(), step)) {
      const double x = p.rect.x + 0.5 * p.rect.width + (v - p.centre_mm.x()) * p.px_per_mm;
      const bool zero = std::abs(v) < 1e-6 * step;
      if (s.layers.grid) dl->AddLine(V(x, p.rect.y), V(x, p.rect.y + p.rect.height), zero ? kGridZero : kGridMinor, 1.0f);
      dl->AddLine(V(x, p.rect.y + p.rect.height), V(x, p.rect.y + p.rect.height + 4), kPanelBorder, 1.0f);
      std::snprintf(buf, sizeof buf, "%g", zero ? 0.0 : v);
      const ImVec2 ts = ImGui::CalcTextSize(buf);
      dl->AddText(V(x - 0.5 * ts.x, p.rect.y + p.rect.height + 5), kTextDim, buf);
    }
    for (const double v : TickValues(lo.y(), hi.y(), step)) {
      const double y = p.rect.y + 0.5 * p.rect.height - (v - p.centre_mm.y()) * p.px_per_mm;
      const bool zero = std::abs(v) < 1e-6 * step;
      if (s.layers.grid) dl->AddLine(V(p.rect.x, y), V(p.rect.x + p.rect.width, y), zero ? kGridZero : kGridMinor, 1.0f);
      dl->AddLine(V(p.rect.x - 4, y), V(p.rect.x, y), kPanelBorder, 1.0f);
      std::snprintf(buf, sizeof buf, "%g", zero ? 0.0 : v);
      const ImVec2 ts = ImGui::CalcTextSize(buf);
      dl->AddText(V(p.rect.x - 7 - ts.x, y - 0.5 * ts.y), kTextDim, buf);
    }
    {
      std::snprintf(buf, sizeof buf, "%s [mm]", HorizontalAxisName(p.view));
      const ImVec2 ts = ImGui::CalcTextSize(buf);
      dl->AddText(V(p.rect.x + 0.5 * p.rect.width - 0.5 * ts.x, p.rect.y + p.rect.height + 7 + ts.y),
                  kText, buf);
      std::snprintf(buf, sizeof buf, "%s [mm]", VerticalAxisName(p.view));
      dl->AddText(V(p.rect.x - layout.left_px + 4, p.rect.y - ts.y - 6), kText, buf);
    }

    dl->PushClipRect(r0, r1, true);
    // Workspace: dashed outline of the levitation cylinder.
    if (s.layers.workspace) {
      const double r_mm = rig_.workspace.xy_radius_m * kMmPerM;
      const double z0 = rig_.workspace.z_min_m * kMmPerM, z1 = rig_.workspace.z_max_m * kMmPerM;
      if (p.view == View::kXY) {
        const Eigen::Vector2d c = p.ToPixel(Eigen::Vector3d::Zero());
        const int n = 72;
        for (int k = 0; k < n; k += 2) {
          const double a0 = 2 * kPi * k / n, a1 = 2 * kPi * (k + 1) / n;
          dl->AddLine(V(c.x() + r_mm * p.px_per_mm * std::cos(a0), c.y() - r_mm * p.px_per_mm * std::sin(a0)),
                      V(c.x() + r_mm * p.px_per_mm * std::cos(a1), c.y() - r_mm * p.px_per_mm * std::sin(a1)),
                      kWorkspace, 1.2f);
        }
      } else {
        const Eigen::Vector3d a = p.view == View::kXZ ? Eigen::Vector3d(-r_mm, 0, z0) : Eigen::Vector3d(0, -r_mm, z0);
        const Eigen::Vector3d b = p.view == View::kXZ ? Eigen::Vector3d(r_mm, 0, z1) : Eigen::Vector3d(0, r_mm, z1);
        const ImVec2 pa = V(p.ToPixel(a)), pb = V(p.ToPixel(b));
        DashedLine(dl, ImVec2(pa.x, pa.y), ImVec2(pb.x, pa.y), kWorkspace, 5, 1.2f);
        DashedLine(dl, ImVec2(pb.x, pa.y), ImVec2(pb.x, pb.y), kWorkspace, 5, 1.2f);
        DashedLine(dl, ImVec2(pb.x, pb.y), ImVec2(pa.x, pb.y), kWorkspace, 5, 1.2f);
        DashedLine(dl, ImVec2(pa.x, pb.y), ImVec2(pa.x, pa.y), kWorkspace, 5, 1.2f);
      }
    }
    // Coils, far ones first.
    if (s.layers.coils) {
      std::vector<int> order(rig_.coils.size());
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        return Depth(p.view, rig_.coils[static_cast<std::size_t>(a)].centre_m) <
               Depth(p.view, rig_.coils[static_cast<std::size_t>(b)].centre_m);
      });
      for (int i : order) {
        const CoilSpec& c = rig_.coils[static_cast<std::size_t>(i)];
        const double current =
            state.currents.have && static_cast<std::size_t>(i) < state.currents.current_A.size()
                ? state.currents.current_A[static_cast<std::size_t>(i)]
                : 0.0;
        const Rgba col = CoilColour(current, c.current_limit_A > 0 ? c.current_limit_A : limit_default);
        const Eigen::Vector2d ctr = p.ToPixel(c.centre_m * kMmPerM);
        const double hw = c.outer_radius_m * kMmPerM * p.px_per_mm;
        const double hh = p.view == View::kXY ? hw : 0.5 * c.height_m * kMmPerM * p.px_per_mm;
        const ImVec2 a = V(ctr.x() - hw, ctr.y() - hh), b = V(ctr.x() + hw, ctr.y() + hh);
        dl->AddRectFilled(a, b, ToU32(col), 2.0f);
        dl->AddRect(a, b, ToU32(Rgba{col.r * 0.55f, col.g * 0.55f, col.b * 0.55f, 1.0f}), 2.0f, 0, 1.0f);
        if (p.view == View::kXY) {
          dl->AddCircle(V(ctr), static_cast<float>(c.inner_radius_m * kMmPerM * p.px_per_mm),
                        ToU32(Rgba{col.r * 0.75f, col.g * 0.75f, col.b * 0.75f, 1.0f}), 24, 1.0f);
        }
      }
    }
    // Sensors: field lines under the dots.
    if (s.layers.sensors) {
      std::vector<int> order(num_sensors);
      for (std::size_t i = 0; i < num_sensors; ++i) order[i] = static_cast<int>(i);
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        return Depth(p.view, rig_.sensors[static_cast<std::size_t>(a)].position_m) <
               Depth(p.view, rig_.sensors[static_cast<std::size_t>(b)].position_m);
      });
      for (int i : order) {
        const std::size_t si = static_cast<std::size_t>(i);
        const Eigen::Vector2d c = p.ToPixel(rig_.sensors[si].position_m * kMmPerM);
        if (have_field && s.layers.field) {
          const double mag = field_gauss[si].norm();
          const FieldLine fl = FieldLineLength(mag, s.field_gain_mm_per_gauss, s.field_min_mm,
                                               s.field_max_mm, s.direction_only_mm);
          if (fl.length_mm > 0.0 && mag > 0.0) {
            const Eigen::Vector2d d = p.ToPixelOffset(field_gauss[si] / mag * fl.length_mm);
            dl->AddLine(V(c), V(c + d), fl.shows_magnitude ? kFieldRed : kFieldWeak,
                        fl.shows_magnitude ? 2.2f : 1.6f);
          }
        }
        if (have_field && saturated[si]) dl->AddCircle(V(c), 7.5f, kSaturated, 20, 2.2f);
        dl->AddCircleFilled(V(c), 4.0f, kSensorDot, 16);
      }
    }
    // Estimates and truth.
    auto draw_pose = [&](const PoseState& pose, bool truth) {
      const Rgba col = LocalizerColour(truth ? "TRUTH" : pose.name);
      const Eigen::Vector3d pos_mm = pose.position_m * kMmPerM;
      const Eigen::Vector2d c = p.ToPixel(pos_mm);
      const Eigen::Vector2d d = p.ToPixelOffset(pose.direction * s.estimate_line_mm);
      const bool ok = pose.status == 0;
      if (truth) {
        dl->AddLine(V(c), V(c + d), ToU32(col, 0.8f), 1.5f);
        dl->AddCircle(V(c), 8.5f, ToU32(col), 24, 1.8f);
        return;
      }
      dl->AddLine(V(c), V(c + d), ToU32(col), 3.0f);
      if (ok) {
        dl->AddCircleFilled(V(c), 6.0f, ToU32(col), 20);
        dl->AddCircle(V(c), 6.5f, IM_COL32(255, 255, 255, 255), 20, 1.5f);
      } else {
        dl->AddCircle(V(c), 6.0f, ToU32(col), 20, 2.5f);
      }
    };
    if (s.layers.truth && state.have_truth && !s.hidden["TRUTH"]) draw_pose(state.truth, true);
    if (s.layers.estimates) {
      // The optical tracker (the reference) first, so magnetic estimates stay visible on it.
      auto opto = state.poses.find("OPTOTRAK");
      if (opto != state.poses.end() && !s.hidden["OPTOTRAK"]) draw_pose(opto->second, false);
      for (const auto& [name, pose] : state.poses) {
        if (name != "OPTOTRAK" && !s.hidden[name]) draw_pose(pose, false);
      }
    }
    dl->PopClipRect();
    dl->AddRect(r0, r1, kPanelBorder, 0.0f, 0, 1.0f);
  }

  // --- Statistics, top left (section 3.8.2: time since start, iterations, update rates).
  const ImGuiWindowFlags overlay = ImGuiWindowFlags_NoTitleBar | ImGuiWindowFlags_AlwaysAutoResize |
                                   ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoFocusOnAppearing |
                                   ImGuiWindowFlags_NoNav | ImGuiWindowFlags_NoMove;
  if (s.layers.stats) {
    ImGui::SetNextWindowPos(ImVec2(8, 8));
    ImGui::Begin("##stats", nullptr, overlay);
    if (g_font_bold != nullptr) ImGui::PushFont(g_font_bold);
    ImGui::TextUnformatted("magloc viewer");
    if (g_font_bold != nullptr) ImGui::PopFont();
    ImGui::SameLine();
    ImGui::TextDisabled("%s", state.source_label.c_str());
    if (session.replay) {
      ImGui::Text("Time since start %7.2f s    replay %.2f / %.2f s  x%g  %s", session.session_s,
                  session.replay_time_s, session.replay_duration_s, session.replay_speed,
                  session.paused ? "paused" : "playing");
    } else {
      ImGui::Text("Time since start %7.2f s    bus messages %lld", session.session_s,
                  static_cast<long long>(state.messages));
    }
    const ImGuiTableFlags tf = ImGuiTableFlags_SizingFixedFit | ImGuiTableFlags_RowBg |
                               ImGuiTableFlags_BordersInnerH;
    if (ImGui::BeginTable("##rates", 5, tf)) {
      ImGui::TableSetupColumn("Thread");
      ImGui::TableSetupColumn("Iterations");
      ImGui::TableSetupColumn("Rate");
      ImGui::TableSetupColumn("Solver");
      ImGui::TableSetupColumn("State");
      ImGui::TableHeadersRow();
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      SwatchDot(kSensorDot, 4.0f);
      ImGui::TextUnformatted(state.frame.have ? (state.frame.channel == kChannelFrameRaw ? "Sensors (raw)" : "Sensors") : "Sensors");
      ImGui::TableNextColumn();
      ImGui::Text("%lld", static_cast<long long>(state.frame.rate.count()));
      ImGui::TableNextColumn();
      ImGui::Text("%6.1f Hz", state.frame.rate.rate_hz());
      ImGui::TableNextColumn();
      ImGui::TextUnformatted("");
      ImGui::TableNextColumn();
      if (!state.frame.have) {
        ImGui::TextDisabled("no data");
      } else {
        int sat = 0;
        for (bool v : state.frame.valid) sat += v ? 0 : 1;
        ImGui::Text("seq %d, %d saturated axes, %d faults", state.frame.sequence, sat,
                    state.frame.faults_total);
      }
      for (const auto& [name, pose] : state.poses) {
        ImGui::TableNextRow();
        ImGui::TableNextColumn();
        SwatchDot(ToU32(LocalizerColour(name)), 5.0f);
        ImGui::TextUnformatted(name.c_str());
        ImGui::TableNextColumn();
        ImGui::Text("%lld", static_cast<long long>(pose.rate.count()));
        ImGui::TableNextColumn();
        // Measured by the viewer once a 1 s window has passed; until then the localizer's own.
        ImGui::Text("%6.1f Hz", pose.rate.rate_hz() > 0 ? pose.rate.rate_hz() : pose.published_rate_hz);
        ImGui::TableNextColumn();
        ImGui::Text("%d it", pose.iterations);
        ImGui::TableNextColumn();
        const Eigen::Vector3d p_mm = pose.position_m * kMmPerM;
        if (pose.status == 0) {
          ImGui::Text("(%.1f, %.1f, %.1f) mm", p_mm.x(), p_mm.y(), p_mm.z());
        } else {
          ImGui::TextColored(ImVec4(0.8f, 0.3f, 0.0f, 1.0f), "%s%s%s", StatusName(pose.status),
                             pose.reason.empty() ? "" : ": ", pose.reason.c_str());
        }
      }
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::TextUnformatted("Viewer");
      ImGui::TableNextColumn();
      ImGui::Text("%lld", static_cast<long long>(session.viewer_frames));
      ImGui::TableNextColumn();
      if (interactive) ImGui::Text("%6.1f Hz", session.viewer_fps);
      else ImGui::TextDisabled("headless");
      ImGui::TableNextColumn();
      ImGui::TextUnformatted("");
      ImGui::TableNextColumn();
      if (state.status.have) {
        ImGui::Text("controller %s%s%s, %.0f Hz", state.status.state.c_str(),
                    state.status.message.empty() ? "" : ": ", state.status.message.c_str(),
                    state.status.control_rate_hz);
      } else {
        ImGui::TextDisabled("press h for help");
      }
      ImGui::EndTable();
    }
    if (state.currents.have) {
      double imax = 0.0;
      for (double c : state.currents.current_A) imax = std::max(imax, std::abs(c));
      ImGui::Text("Coils: max |I| %.2f A%s", imax, state.currents.feasible ? "" : "  (request infeasible)");
    }
    if (state.decode_errors > 0) {
      ImGui::TextColored(ImVec4(0.8f, 0.2f, 0.0f, 1.0f), "%lld undecodable messages dropped",
                         static_cast<long long>(state.decode_errors));
    }
    if (!session.status_line.empty()) ImGui::TextUnformatted(session.status_line.c_str());
    overlay_bottom_px_ = std::max(overlay_bottom_px_,
                                  static_cast<double>(ImGui::GetWindowPos().y + ImGui::GetWindowSize().y));
    ImGui::End();
  }

  // --- Legend, top right.
  if (s.layers.legend) {
    ImGui::SetNextWindowPos(ImVec2(static_cast<float>(width) - 8.0f, 8.0f), ImGuiCond_Always, ImVec2(1.0f, 0.0f));
    ImGui::Begin("##legend", nullptr, overlay);
    std::vector<std::string> names(std::begin(kKnownLocalizers), std::end(kKnownLocalizers));
    for (const auto& kv : state.poses) {
      if (std::find(names.begin(), names.end(), kv.first) == names.end()) names.push_back(kv.first);
    }
    if (ImGui::BeginTable("##legend_table", 2, ImGuiTableFlags_SizingFixedFit)) {
      const std::size_t rows = std::max<std::size_t>(names.size() + 1, 4);
      for (std::size_t r = 0; r < rows; ++r) {
        ImGui::TableNextRow();
        ImGui::TableNextColumn();
        if (r < names.size()) {
          const std::string& n = names[r];
          const bool seen = state.poses.count(n) > 0;
          SwatchDot(ToU32(LocalizerColour(n), seen ? 1.0f : 0.35f), 5.5f);
          if (interactive) {
            bool show = !s.hidden[n];
            if (ImGui::Checkbox(("##show" + n).c_str(), &show)) s.hidden[n] = !show;
            ImGui::SameLine();
          }
          if (seen) ImGui::TextUnformatted(n.c_str());
          else ImGui::TextDisabled("%s (no data)", n.c_str());
        } else if (r == names.size()) {
          SwatchDot(ToU32(LocalizerColour("TRUTH")), 6.5f, true);
          if (state.have_truth) ImGui::TextUnformatted("TRUTH");
          else ImGui::TextDisabled("TRUTH (no data)");
        }
        ImGui::TableNextColumn();
        switch (r) {
          case 0: {
            SwatchLine(kFieldRed, 22.0f, 2.2f);
            if (s.field_gain_mm_per_gauss > 0 && have_field) {
              ImGui::Text("field, 10 mm = %.3g G", 10.0 / s.field_gain_mm_per_gauss);
            } else {
              ImGui::TextUnformatted("sensor field");
            }
            break;
          }
          case 1:
            SwatchLine(kFieldWeak, 22.0f, 1.6f);
            ImGui::TextUnformatted("weak field (direction only)");
            break;
          case 2:
            SwatchDot(kSaturated, 6.0f, true);
            ImGui::TextUnformatted("saturated axis");
            break;
          case 3: {
            const double lim = limit_default;
            SwatchSquare(ToU32(CoilColour(lim, lim)));
            SwatchSquare(ToU32(CoilColour(0.25 * lim, lim)));
            SwatchSquare(ToU32(CoilColour(0.0, lim)));
            SwatchSquare(ToU32(CoilColour(-0.25 * lim, lim)));
            SwatchSquare(ToU32(CoilColour(-lim, lim)));
            ImGui::Text("coil +%g .. 0 .. -%g A", lim, lim);
            break;
          }
          default:
            break;
        }
      }
      ImGui::EndTable();
    }
    overlay_bottom_px_ = std::max(overlay_bottom_px_,
                                  static_cast<double>(ImGui::GetWindowPos().y + ImGui::GetWindowSize().y));
    ImGui::End();
  }

  if (!interactive || requests == nullptr) return;

  // --- Controls (interactive).
  if (s.layers.controls) {
    ImGui::SetNextWindowPos(ImVec2(static_cast<float>(width) * 0.5f, 8.0f), ImGuiCond_Once, ImVec2(0.5f, 0.0f));
    ImGui::SetNextWindowCollapsed(true, ImGuiCond_Once);  // a title bar until opened
    ImGui::Begin("Controls (c)", &s.layers.controls, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings);
    if (session.replay) {
      if (ImGui::Button(session.paused ? "Play" : "Pause")) requests->toggle_pause = true;
      ImGui::SameLine();
      if (ImGui::Button("Step")) requests->step = true;
      ImGui::SameLine();
      float speed = static_cast<float>(session.replay_speed);
      ImGui::SetNextItemWidth(140);
      if (ImGui::SliderFloat("speed", &speed, 1.0f / 64.0f, 64.0f, "x%.3g", ImGuiSliderFlags_Logarithmic))
        requests->speed = speed;
      float t = static_cast<float>(session.replay_time_s);
      ImGui::SetNextItemWidth(360);
      if (ImGui::SliderFloat("time [s]", &t, 0.0f, static_cast<float>(session.replay_duration_s), "%.2f")) {
        requests->seek = true;
        requests->seek_to_s = t;
      }
    }
    ImGui::Checkbox("sensors", &s.layers.sensors);
    ImGui::SameLine();
    ImGui::Checkbox("field", &s.layers.field);
    ImGui::SameLine();
    ImGui::Checkbox("coils", &s.layers.coils);
    ImGui::SameLine();
    ImGui::Checkbox("estimates", &s.layers.estimates);
    ImGui::SameLine();
    ImGui::Checkbox("truth", &s.layers.truth);
    ImGui::SameLine();
    ImGui::Checkbox("grid", &s.layers.grid);
    ImGui::SameLine();
    ImGui::Checkbox("workspace", &s.layers.workspace);
    ImGui::Checkbox("auto field scale", &s.auto_field_gain);
    ImGui::SameLine();
    float gain = static_cast<float>(s.field_gain_mm_per_gauss);
    ImGui::SetNextItemWidth(160);
    if (ImGui::SliderFloat("mm/G", &gain, 0.01f, 100.0f, "%.3g", ImGuiSliderFlags_Logarithmic)) {
      s.field_gain_mm_per_gauss = gain;
      s.auto_field_gain = false;
    }
    if (ImGui::Button("Reset views (r)")) requests->reset_views = true;
    ImGui::SameLine();
    if (ImGui::Button("Screenshot (p)")) requests->screenshot = true;
    ImGui::SameLine();
    if (ImGui::Button("Help (h)")) s.layers.help = !s.layers.help;
    ImGui::End();
  }
  if (s.layers.help) {
    ImGui::SetNextWindowPos(ImVec2(static_cast<float>(width) * 0.5f, static_cast<float>(height) * 0.5f),
                            ImGuiCond_Always, ImVec2(0.5f, 0.5f));
    ImGui::Begin("Help (h to close)", &s.layers.help, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings);
    ImGui::TextUnformatted(
        "Mouse wheel       zoom the projection under the cursor\n"
        "Left drag         pan it;  double click: reset it\n"
        "r                 reset all views\n"
        "1..7              toggle sensors, field lines, coils, estimates,\n"
        "                  truth, grid, workspace\n"
        "t / l / c         statistics / legend / controls\n"
        "space             pause / play (replay)\n"
        "right or .        step one sensor frame (replay)\n"
        "left / home       back 1 s / to the start (replay)\n"
        "+ / -             replay speed x2 / /2\n"
        "p or F12          screenshot (viewer-YYYYmmdd-HHMMSS.png)\n"
        "q or Esc          quit\n\n"
        "Sensors: blue dots; red line = field (length by magnitude), blue line =\n"
        "weak field (direction only), orange ring = saturated axis.\n"
        "Coils: grey 0 A, red +, blue -, bolder with |current|.\n"
        "Estimates: coloured dot + line along the magnet direction; black ring = truth.");
    ImGui::End();
  }
}

}  // namespace magloc::viewer
