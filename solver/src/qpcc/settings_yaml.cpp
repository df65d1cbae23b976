#include "ciid/qpcc/settings_yaml.hpp"

#include <filesystem>
#include <map>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"

namespace ciid::qpcc {

void apply_settings_yaml(const YAML::Node& map, Settings& s, const std::string& file,
                         const std::string& prefix) {
  using detail::join_key;
  if (!map.IsMap()) throw ConfigError(file, prefix, "expected a mapping of setting: value");
  const std::map<std::string, double*> nums{{"eps_abs", &s.eps_abs},
                                            {"eps_rel", &s.eps_rel},
                                            {"time_limit_us", &s.time_limit_us},
                                            {"penalty_init", &s.penalty_init},
                                            {"penalty_increase", &s.penalty_increase},
                                            {"penalty_max", &s.penalty_max},
                                            {"bcl_alpha", &s.bcl_alpha},
                                            {"bcl_beta", &s.bcl_beta},
                                            {"bcl_eta_init", &s.bcl_eta_init},
                                            {"bcl_omega_init", &s.bcl_omega_init},
                                            {"bcl_restart_ratio", &s.bcl_restart_ratio},
                                            {"mode_penalty_ratio", &s.mode_penalty_ratio},
                                            {"polish_slide_threshold", &s.polish_slide_threshold}};
  const std::map<std::string, int*> ints{{"max_iter", &s.max_iter},
                                         {"max_outer_iter", &s.max_outer_iter},
                                         {"max_inner_iter", &s.max_inner_iter},
                                         {"polish_stable_iter", &s.polish_stable_iter},
                                         {"polish_max_solves", &s.polish_max_solves},
                                         {"polish_reuse_hessian_steps", &s.polish_reuse_hessian_steps},
                                         {"explore_directions", &s.explore_directions},
                                         {"explore_pairs_max_contacts", &s.explore_pairs_max_contacts},
                                         {"explore_max_solves", &s.explore_max_solves}};
  const std::map<std::string, bool*> bools{{"warm_start", &s.warm_start},
                                           {"polish", &s.polish},
                                           {"polish_try_stick", &s.polish_try_stick},
                                           {"polish_try_slide", &s.polish_try_slide},
                                           {"polish_analytic_hessian", &s.polish_analytic_hessian},
                                           {"polish_reuse_hessian", &s.polish_reuse_hessian},
                                           {"explore_cold", &s.explore_cold},
                                           {"explore_warm", &s.explore_warm}};
  for (const auto& kv : map) {
    if (!kv.first.IsScalar()) throw ConfigError(file, prefix, "setting names must be plain words");
    const std::string name = kv.first.as<std::string>();
    const std::string key = join_key(prefix, name);
    if (auto n = nums.find(name); n != nums.end())
      *n->second = detail::read_double(kv.second, file, key);
    else if (auto i = ints.find(name); i != ints.end())
      *i->second = detail::read_int(kv.second, file, key);
    else if (auto b = bools.find(name); b != bools.end())
      *b->second = detail::read_bool(kv.second, file, key);
    else
      throw ConfigError(file, key, "unknown setting (the keys of qpcc::Settings: docs/qpcc.md)");
  }
  auto bad = [&](const char* name, const char* why) { throw ConfigError(file, join_key(prefix, name), why); };
  if (!(s.eps_abs >= 0 && s.eps_rel >= 0 && s.eps_abs + s.eps_rel > 0))
    bad("eps_abs", "tolerances must be >= 0 and not both 0");
  if (s.max_iter <= 0) bad("max_iter", "must be > 0");
  if (s.max_outer_iter <= 0) bad("max_outer_iter", "must be > 0");
  if (s.max_inner_iter <= 0) bad("max_inner_iter", "must be > 0");
  if (!(s.penalty_init > 0)) bad("penalty_init", "must be > 0");
  if (!(s.penalty_increase > 1)) bad("penalty_increase", "must be > 1");
  if (!(s.penalty_max >= 1)) bad("penalty_max", "must be >= 1");
  if (!(s.bcl_eta_init > 0)) bad("bcl_eta_init", "must be > 0");
  if (!(s.bcl_omega_init > 0)) bad("bcl_omega_init", "must be > 0");
  if (!(s.bcl_restart_ratio == 0 || s.bcl_restart_ratio > 1))
    bad("bcl_restart_ratio", "must be 0 (never) or > 1");
  if (!(s.time_limit_us >= 0)) bad("time_limit_us", "must be >= 0");
  if (!(s.mode_penalty_ratio >= 1)) bad("mode_penalty_ratio", "must be >= 1");
  if (s.polish_stable_iter <= 0) bad("polish_stable_iter", "must be > 0");
  if (s.polish_max_solves <= 0) bad("polish_max_solves", "must be > 0");
  if (s.polish_reuse_hessian_steps < 0) bad("polish_reuse_hessian_steps", "must be >= 0");
  if (!(s.polish_slide_threshold >= 0)) bad("polish_slide_threshold", "must be >= 0");
  if (s.explore_directions <= 0) bad("explore_directions", "must be > 0");
  if (s.explore_pairs_max_contacts < 0) bad("explore_pairs_max_contacts", "must be >= 0");
  if (s.explore_max_solves < 0) bad("explore_max_solves", "must be >= 0");
  if ((s.explore_cold || s.explore_warm) && !s.polish)
    bad(s.explore_cold ? "explore_cold" : "explore_warm", "the neighbourhood search needs polish: true");
}

Settings read_settings_yaml(const std::string& path) {
  Settings s;
  if (std::filesystem::is_directory(path)) throw ConfigError(path, "", "is a directory, not a settings file");
  const YAML::Node root = ciid::detail::load_yaml_file(path);
  if (root.IsNull()) return s;
  apply_settings_yaml(root, s, path, "");
  return s;
}

}  // namespace ciid::qpcc
