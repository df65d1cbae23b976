#pragma once
// Where `ciid scenario` and `ciid plot` find the shipped configs and the plot script: next to the
// executable in a build tree (build/cli/ciid → configs/, scripts/ of the source tree), or in an
// installed tree (bin/ciid → share/ciid/). Configure-time helpers (they allocate).
#include <filesystem>
#include <string>

namespace ciid::cli {

// The source or share folder holding configs/ (and scripts/), or "" if none is found.
std::filesystem::path data_root();
// Runs the scenario plot script on a trace; returns its exit code (prints its output).
int run_plot_script(const std::filesystem::path& trace, const std::filesystem::path& out_dir,
                    const std::string& layout, const std::string& title);

}  // namespace ciid::cli
