#include "carf/pairs/pairs_io.h"

#include <charconv>
#include <istream>
#include <ostream>
#include <sstream>

#include <fmt/format.h>

#include "carf/core/error.h"

namespace carf::pairs {

namespace {

const std::string& CheckedName(const std::string& name) {
  if (name.find_first_of("\t\r\n") != std::string::npos) {
    ThrowInput("image name '{}' contains a tab or line break; it cannot be written to pairs.tsv", name);
  }
  return name;
}

std::vector<std::string> SplitTabs(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t tab = line.find('\t', start);
    fields.push_back(line.substr(start, tab == std::string::npos ? std::string::npos : tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  return fields;
}

double ParseDouble(const std::string& s, const std::string& source, size_t line_no) {
  // strtod (not from_chars: its floating-point overloads are missing from
  // older standard libraries); the whole field must parse.
  char* end = nullptr;
  const double value = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size()) {
    ThrowInput("{}:{}: '{}' is not a number", source, line_no, s);
  }
  return value;
}

uint32_t ParseCount(const std::string& s, const std::string& source, size_t line_no) {
  uint32_t value = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (s.empty() || ec != std::errc() || ptr != s.data() + s.size()) {
    ThrowInput("{}:{}: '{}' is not a point count", source, line_no, s);
  }
  return value;
}

}  // namespace

void WritePairsTsv(const CovisibilityGraph& graph, const MinedPairs& mined, std::ostream& out) {
  out << kPairsHeader << '\n';
  fmt::memory_buffer buf;
  for (const MinedPair& m : mined.pairs) {
    buf.clear();
    fmt::format_to(std::back_inserter(buf), "{}\t{}\t{}\t{}\t{}\t{}\n", CheckedName(graph.views[m.view_a].name),
                   CheckedName(graph.views[m.view_b].name), m.score, m.shared, m.overlap_min, m.jaccard);
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  }
}

void WriteUnpairedTsv(const CovisibilityGraph& graph, const MinedPairs& mined, std::ostream& out) {
  out << kUnpairedHeader << '\n';
  for (const UnpairedView& u : mined.unpaired) {
    const ViewInfo& view = graph.views[u.view];
    out << fmt::format("{}\t{}\t{}\t{}\n", CheckedName(view.name), UnpairedReasonName(u.reason),
                       view.num_points, u.best_score);
  }
}

std::vector<PairRow> ReadPairsTsv(std::istream& in, const std::string& source) {
  std::vector<PairRow> rows;
  std::string line;
  size_t line_no = 0;
  if (!std::getline(in, line)) ThrowInput("{}: empty file (expected the header '{}')", source, kPairsHeader);
  ++line_no;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != kPairsHeader) ThrowInput("{}:1: unexpected header (expected '{}')", source, kPairsHeader);
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::vector<std::string> f = SplitTabs(line);
    if (f.size() != 6) ThrowInput("{}:{}: expected 6 tab-separated columns, found {}", source, line_no, f.size());
    PairRow row;
    row.view_a = f[0];
    row.view_b = f[1];
    row.overlap = ParseDouble(f[2], source, line_no);
    row.shared_points = ParseCount(f[3], source, line_no);
    row.overlap_min = ParseDouble(f[4], source, line_no);
    row.jaccard = ParseDouble(f[5], source, line_no);
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace carf::pairs
