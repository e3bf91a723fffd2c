// "Did you mean": what a command line that CLI11 refused got wrong, said the way a user reads
// it (the subcommand, the word, the nearest name that exists), instead of CLI11's list of
// arguments "not expected".
#pragma once

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace magloc::app {

/// Edit distance (insertions, deletions, substitutions, adjacent transpositions).
int EditDistance(const std::string& a, const std::string& b);

/// The closest of `names` to `word` when it is close enough to be a typo (distance at most 2, or
/// a third of the word's length), else "".
std::string NearestName(const std::string& word, const std::vector<std::string>& names);

/// Walks `args` (argv without the program name) through `app`'s subcommands and options and
/// describes the first word that is neither ("sim: unknown subcommand 'localise' (did you mean
/// 'localize'?)", "sim localize: unknown flag --nosie (did you mean --noise?)"); "" when every
/// word is known (the error is another kind: let CLI11's message stand).
std::string DiagnoseCommandLine(const CLI::App& app, const std::vector<std::string>& args);

}  // namespace magloc::app
