#include "magloc/core/quote.h"

#include <cstdio>

namespace magloc {

std::string Quoted(const std::string& text, std::size_t max_chars) {
  std::string out = "'";
  const std::size_t n = text.size() > max_chars ? max_chars : text.size();
  for (std::size_t k = 0; k < n; ++k) {
    const auto c = static_cast<unsigned char>(text[k]);
    if (c < 0x20 || c == 0x7f) {
      char hex[5];
      std::snprintf(hex, sizeof hex, "\\x%02x", static_cast<unsigned>(c));
      out += hex;
    } else {
      out += static_cast<char>(c);
    }
  }
  if (text.size() > max_chars) return out + "...' (" + std::to_string(text.size()) + " characters)";
  return out + "'";
}

}  // namespace magloc
