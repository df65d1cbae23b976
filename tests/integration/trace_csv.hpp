#pragma once
// A CSV as `ciid record` writes it (the daemon's trace): a header row, then one row per tick;
// an empty cell is a value not measured on that tick (NaN).
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "process.hpp"

namespace ciid::test {

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  }
  double num(std::size_t row, int c) const {
    const std::string& s = rows[row][static_cast<std::size_t>(c)];
    return s.empty() ? std::nan("") : std::stod(s);
  }
};

inline Csv read_csv(const std::string& path) {
  Csv c;
  std::istringstream in(ciid::test::read_file(path));
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> out;
    std::string cell;
    std::istringstream ls(l);
    while (std::getline(ls, cell, ',')) out.push_back(cell);
    if (!l.empty() && l.back() == ',') out.emplace_back();
    return out;
  };
  if (std::getline(in, line)) c.header = split(line);
  while (std::getline(in, line))
    if (!line.empty()) c.rows.push_back(split(line));
  return c;
}

}  // namespace ciid::test
