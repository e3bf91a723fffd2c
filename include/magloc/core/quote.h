// Input echoed in a message: quoted, cut when long, control bytes shown. A 100 KB cell of a
// CSV or a YAML scalar comes back as its first 60 characters, "..." and its length, never whole.
#pragma once

#include <cstddef>
#include <string>

namespace magloc {

inline constexpr std::size_t kMaxQuotedChars = 60;

/// 'text', or 'first 60 characters...' (N characters) when longer; bytes below 0x20 and 0x7f
/// as \xNN.
std::string Quoted(const std::string& text, std::size_t max_chars = kMaxQuotedChars);

}  // namespace magloc
