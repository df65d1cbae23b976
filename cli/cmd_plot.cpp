// `ciid plot TRACE.csv --out DIR [--layout auto|sanding|jumping|generic] [--title T]`: the paper's
// figures from a scenario trace (Fig. 4 layout for sanding, Fig. 5 for jumping) as PNG, drawn by
// scripts/plot_scenario.py with Debian's matplotlib (/usr/bin/python3: other Pythons may lack it).
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdlib>
#include <iostream>
#include <vector>

#include "command_registry.hpp"
#include "scenario_paths.hpp"

namespace ciid::cli {

std::filesystem::path data_root() {
  namespace fs = std::filesystem;
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("CIID_DATA_DIR"); env && *env) candidates.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path() / ".." / "..");  // build/cli/ciid → source tree
    candidates.push_back(exe.parent_path() / ".." / "share" / "ciid");
  }
  candidates.push_back(fs::current_path());
#ifdef CIID_SOURCE_DIR_DEFAULT
  candidates.emplace_back(CIID_SOURCE_DIR_DEFAULT);  // the source tree this binary was built from
#endif
  for (const fs::path& c : candidates)
    if (fs::is_directory(c / "configs" / "scenarios")) return fs::weakly_canonical(c);
  return {};
}

int run_plot_script(const std::filesystem::path& trace, const std::filesystem::path& out_dir,
                    const std::string& layout, const std::string& title) {
  const std::filesystem::path script = data_root() / "scripts" / "plot_scenario.py";
  if (!std::filesystem::exists(script)) {
    std::cerr << "ciid plot: " << script << " not found (set CIID_DATA_DIR to the source tree)\n";
    return 2;
  }
  std::vector<std::string> args = {"/usr/bin/python3", script.string(), trace.string(), "--out",
                                   out_dir.string(),   "--layout",      layout};
  if (!title.empty()) {
    args.emplace_back("--title");
    args.push_back(title);
  }
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) {
    std::cerr << "ciid plot: fork failed\n";
    return 1;
  }
  if (pid == 0) {
    execv(argv[0], argv.data());
    std::cerr << "ciid plot: cannot run /usr/bin/python3 (install python3-matplotlib)\n";
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 1;
}

namespace {

void add_plot_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("plot", "Plot a scenario trace (paper Fig. 4 / Fig. 5 layouts) as PNG");
  static std::string trace, out, layout = "auto", title;
  cmd->add_option("trace", trace, "trace CSV written by `ciid scenario`")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", out, "folder for the PNG files")->required();
  cmd->add_option("--layout", layout, "auto (from the columns), sanding, jumping or generic")
      ->check(CLI::IsMember({"auto", "sanding", "jumping", "generic"}));
  cmd->add_option("--title", title, "figure title");
  cmd->callback([] {
    std::filesystem::create_directories(out);
    const int rc = run_plot_script(trace, out, layout, title);
    if (rc != 0) throw Exit{rc};
  });
}
const Registrar registrar{"plot", &add_plot_command};

}  // namespace
}  // namespace ciid::cli
