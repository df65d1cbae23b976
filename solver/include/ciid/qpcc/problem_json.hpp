#pragma once
// qpcc::Problem as JSON: the file `ciid solve --problem` reads (keys in docs/qpcc.md) and the daemon's
// `controller.dump_problems` writes. One reader and one writer, so a dumped problem replays with the
// very numbers the solver saw (17 significant digits: a write/read round trip is bit-exact).
// Configure time / non-real-time only (allocates, throws ciid::ConfigError naming file and key).
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>

#include "ciid/qpcc/qpcc.hpp"

namespace ciid::qpcc {

// The optional "meta" object of a problem file: what the writer knew of the solve that saw the
// problem. A solve ignores it. Numbers that were not finite are written null and read back as NaN.
struct ProblemMeta {
  std::uint64_t tick = 0;    // the daemon's tick number
  std::int64_t time_ns = 0;  // the tick's time (CLOCK_MONOTONIC, or the lockstep clock)
  Status status = Status::NotRun;
  int iterations_inner = 0;
  double primal_residual = 0, dual_residual = 0, complementarity = 0;
  double solve_time_us = 0;
  bool warm_started = false;
};

// Reads a problem file. Every key is checked (sizes, finite numbers, μ ≥ 0, W ≥ 0, lo ≤ hi, D
// symmetric, no unknown key); bounds at or beyond ±1e30 become ±inf. A "meta" object is checked
// too (its keys and types); when meta is not null it gets the file's meta, or nullopt without one.
Problem read_problem_json(const std::string& path, std::optional<ProblemMeta>* meta = nullptr);
// The same from a stream; `name` stands for the file in errors.
Problem read_problem_json(std::istream& in, const std::string& name,
                          std::optional<ProblemMeta>* meta = nullptr);

// Writes every key the reader knows (matrices as arrays of rows, one row a line), numbers with 17
// significant digits, infinite bounds as ±1e30; other non-finite numbers as null (kept for a
// look, but the reader rejects them: such a file does not replay). With meta, adds "meta".
void write_problem_json(std::ostream& out, const Problem& p, const ProblemMeta* meta = nullptr);

}  // namespace ciid::qpcc
